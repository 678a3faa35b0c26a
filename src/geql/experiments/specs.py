"""Declarative experiment specs: one TOML file per figure of the paper.

A spec names the environment, the grid of agent configurations, the scales (``quick`` and
``paper``), shared agent hyperparameters, plot styles and the paper's claims for the figure. The
runner, store, report and CLI read nothing else, so a new figure is a new TOML file under
``geql/experiments/specs/`` (or any path passed to ``geql run``), never a code change.

The *results identity* of a spec at a given episode count is everything that changes a trial's
numbers: env id and options, featurizer, root seed, episodes, and the ordered configurations with
their merged agent options. Its SHA-256 is the spec hash that guards a results folder. Trial count,
claims, styles and prose are deliberately outside it, so raising ``--trials`` adds trials and
editing a claim does not invalidate finished runs.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from geql import registry
from geql.errors import ConfigError

CLAIM_KINDS = ("greater", "no_difference", "learns", "positive")
# The kinds that name configs, not pairs.
CONFIG_CLAIMS = ("learns", "positive")
CLAIM_METRICS = ("run_mean", "last_mean")
SCALES = ("quick", "paper")
# Bumped whenever the meaning of stored results changes, so old folders are refused, not misread.
RESULTS_FORMAT = 1


@dataclass(frozen=True)
class ConfigSpec:
    """One curve of a figure: an approximator, an exploration and optional overrides.

    ``exploration`` is ``None`` for agents that explore by construction (``rmax``). ``band``
    draws the +-2 standard-error band; ``color``/``linestyle``/``label`` override the defaults
    of :mod:`geql.experiments.plots`.
    """

    name: str
    approximator: str
    exploration: str | None
    agent_kwargs: dict[str, Any] = field(default_factory=dict)
    label: str | None = None
    color: str | None = None
    linestyle: str | None = None
    band: bool | None = None


@dataclass(frozen=True)
class Scale:
    """How big a run is: trials per configuration and episodes per trial."""

    trials: int
    episodes: int


@dataclass(frozen=True)
class ClaimSpec:
    """One sentence of the paper, as a test over per-trial metrics.

    ``greater``: for every pair ``(a, b)``, mean(a) > mean(b) with Welch p < ``alpha``.
    ``no_difference``: for every pair, Welch p >= ``alpha``.
    ``learns``: for every config, the per-trial mean of the last ``last_k`` episodes exceeds that
    of the ``last_k`` episodes from episode ``from_episode`` on, with paired t-test p <
    ``alpha``. ``from_episode`` skips what is learning-free by construction: a batch learner is
    Q = 0 (a random-tie policy) until its first retrain, so its first block cannot be compared.
    ``positive``: for every config, the per-trial ``metric`` has a positive mean, one-sample
    t-test p < ``alpha`` (e.g. Hill Climbing's "reaching positive reward").
    """

    id: str
    text: str
    kind: str
    pairs: tuple[tuple[str, str], ...] = ()
    configs: tuple[str, ...] = ()
    metric: str = "run_mean"
    alpha: float = 0.05
    from_episode: int = 0


@dataclass(frozen=True)
class ProfileSpec:
    """A per-step figure of one ``info`` value over an episode (the paper's elevation profile).

    ``info[key]`` relative to its start value at every step of an episode, averaged over the
    trials and the episodes of each of ``blocks`` equal parts of the run: one panel per part, one
    line per config, in the config's colour unless ``colors`` gives this figure its own (the
    paper draws the forest blue in the running averages and black in the elevation profile).
    """

    key: str
    configs: tuple[str, ...]
    blocks: int = 4
    ylabel: str = ""
    colors: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class ExperimentSpec:
    """A figure of the paper as data; see the module docstring."""

    name: str
    title: str
    env_id: str
    configs: tuple[ConfigSpec, ...]
    scales: dict[str, Scale]
    seed: int
    description: str = ""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    featurizer: str | None = None
    agent_kwargs: dict[str, Any] = field(default_factory=dict)
    claims: tuple[ClaimSpec, ...] = ()
    last_k: int = 50
    ylabel: str = "Running average per-episode return"
    step_info: tuple[str, ...] | None = None
    profile: ProfileSpec | None = None
    greedy_episodes: int | None = None
    paper_greedy: dict[str, float] = field(default_factory=dict)
    # Record each trial's saved model size and draw the returns against wall-clock time too.
    compute: bool = False

    def __post_init__(self) -> None:
        _validate(self)

    def config(self, name: str) -> ConfigSpec:
        """The configuration called ``name``."""
        for config in self.configs:
            if config.name == name:
                return config
        raise ConfigError(f"spec {self.name!r} has no config {name!r}")

    def merged_agent_kwargs(self, config: ConfigSpec) -> dict[str, Any]:
        """Spec-wide agent options overridden by the config's own (the results identity)."""
        return {**self.agent_kwargs, **config.agent_kwargs}

    def agent_options(self, config: ConfigSpec) -> dict[str, Any]:
        """What ``make_agent`` gets for ``config``.

        The spec-wide options its components take (the batch learners' ``retrain_every`` does
        not reach the booster), then its own.
        """
        from geql.api import options_taken

        shared = options_taken(
            config.approximator, config.exploration, self.agent_kwargs, self.featurizer
        )
        return shared | config.agent_kwargs

    def scale(self, name: str) -> Scale:
        """The scale called ``name`` (``quick`` or ``paper``)."""
        if name not in self.scales:
            raise ConfigError(
                f"spec {self.name!r} has no scale {name!r}; it has {sorted(self.scales)}"
            )
        return self.scales[name]

    def results_identity(self, episodes: int) -> dict[str, Any]:
        """What a trial's numbers depend on (see the module docstring); hashed by ``spec_hash``."""
        return {
            "results_format": RESULTS_FORMAT,
            "env_id": self.env_id,
            "env_kwargs": self.env_kwargs,
            "featurizer": self.featurizer,
            "seed": self.seed,
            "episodes": episodes,
            **({"step_info": list(self.step_info)} if self.step_info is not None else {}),
            **({"greedy_episodes": self.greedy_episodes} if self.greedy_episodes else {}),
            **({"compute": True} if self.compute else {}),
            "configs": [
                {
                    "name": c.name,
                    "approximator": c.approximator,
                    "exploration": c.exploration,
                    "agent_kwargs": self.merged_agent_kwargs(c),
                    "resolved": self.resolved_parameters(c),
                }
                for c in self.configs
            ],
        }

    def resolved_parameters(self, config: ConfigSpec) -> dict[str, Any]:
        """The hyperparameters ``config``'s agent is built with that differ from their defaults.

        ``make_agent``'s resolution (its preset's values, the spec's options), each component's
        parameters compared with their declared defaults (Algorithm 1's; pinned by a test, so
        they never change silently). Part of the results identity: a preset that changes
        between releases changes the spec hash, and old results are refused instead of mixed
        with new ones; a parameter added at a default that keeps the old behaviour does not,
        so an interrupted sweep still resumes after such an upgrade.
        """
        from geql.api import choose, resolve_parameters
        from geql.config import non_defaults
        from geql.presets import DEFAULT_PRESET

        options = dict(self.agent_options(config))
        preset = options.pop("preset", DEFAULT_PRESET)
        choice = choose(config.approximator, config.exploration, self.featurizer)
        params = resolve_parameters(choice, preset, options, f"config {config.name!r}")
        resolved: dict[str, Any] = {}
        for value in params.values():
            resolved |= non_defaults(value)
        return json.loads(json.dumps(resolved, sort_keys=True, default=str))

    def spec_hash(self, episodes: int) -> str:
        """SHA-256 (hex) of the canonical JSON of :meth:`results_identity`."""
        identity = self.results_identity(episodes)
        canonical = json.dumps(identity, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict that :func:`spec_from_dict` turns back into an equal spec."""
        data = asdict(self)
        data["configs"] = [asdict(c) for c in self.configs]
        data["claims"] = [asdict(c) for c in self.claims]
        data["profile"] = asdict(self.profile) if self.profile is not None else None
        data["scales"] = {k: asdict(v) for k, v in self.scales.items()}
        return data


_FIELD_TYPES = {
    "name": str,
    "title": str,
    "env_id": str,
    "description": str,
    "env_kwargs": dict,
    "agent_kwargs": dict,
    "ylabel": str,
}
LINESTYLES = ("-", "--", "-.", ":", "solid", "dashed", "dashdot", "dotted")


def _validate(spec: ExperimentSpec) -> None:
    where = f"spec {spec.name!r}"
    for name, kind in _FIELD_TYPES.items():
        if not isinstance(getattr(spec, name), kind):
            raise ConfigError(f"{where}: {name} must be a {kind.__name__}")
    if spec.featurizer is not None and not isinstance(spec.featurizer, str):
        raise ConfigError(f"{where}: featurizer must be a name")
    for scale_name, scale in spec.scales.items():
        for field_name in ("trials", "episodes"):
            value = getattr(scale, field_name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f"{where}: scale {scale_name!r} {field_name} must be an integer")
    if not spec.name or not spec.name.replace("-", "").replace("_", "").isalnum():
        raise ConfigError(f"{where}: name must be letters, digits, '-' or '_'")
    if not spec.configs:
        raise ConfigError(f"{where}: needs at least one config")
    names = [c.name for c in spec.configs]
    if len(set(names)) != len(names):
        raise ConfigError(f"{where}: config names must be unique, got {names}")
    for c in spec.configs:
        if not isinstance(c.name, str) or not c.name or "/" in c.name or c.name.startswith("."):
            raise ConfigError(f"{where}: config name {c.name!r} is not a valid folder name")
        if not isinstance(c.agent_kwargs, dict):
            raise ConfigError(f"{where}: config {c.name!r}: agent_kwargs must be a table")
        _validate_style(where, c)
        methods, explorations = registry.methods(), registry.names("explorer")
        if c.approximator not in methods:
            raise ConfigError(
                f"{where}: config {c.name!r} has approximator {c.approximator!r}; "
                f"expected one of {methods}"
            )
        standalone = registry.standalone_agent(c.approximator) is not None
        if standalone and c.exploration is not None:
            raise ConfigError(f"{where}: config {c.name!r}: {c.approximator} takes no exploration")
        if not standalone and c.exploration not in explorations:
            raise ConfigError(
                f"{where}: config {c.name!r} has exploration {c.exploration!r}; "
                f"expected one of {explorations}"
            )
    if not spec.scales:
        raise ConfigError(f"{where}: needs at least one scale")
    for scale_name, scale in spec.scales.items():
        if scale.trials < 1 or scale.episodes < 1:
            raise ConfigError(f"{where}: scale {scale_name!r} needs trials >= 1 and episodes >= 1")
    if isinstance(spec.seed, bool) or not isinstance(spec.seed, int) or spec.seed < 0:
        raise ConfigError(f"{where}: seed must be a non-negative int, got {spec.seed!r}")
    if spec.last_k < 1:
        raise ConfigError(f"{where}: last_k must be >= 1, got {spec.last_k}")
    if spec.step_info is not None and not all(
        isinstance(k, str) and k.isidentifier() for k in spec.step_info
    ):
        raise ConfigError(f"{where}: step_info must be a list of info key names")
    _validate_agent_options(spec)
    for claim in spec.claims:
        _validate_claim(spec, claim)
    if spec.profile is not None:
        _validate_profile(spec, spec.profile)
    if spec.greedy_episodes is not None and (
        isinstance(spec.greedy_episodes, bool)
        or not isinstance(spec.greedy_episodes, int)
        or not 1 <= spec.greedy_episodes <= 100_000
    ):
        raise ConfigError(f"{where}: greedy_episodes must be an integer from 1 to 100000")
    if not isinstance(spec.compute, bool):
        raise ConfigError(f"{where}: compute must be true or false")
    unknown = sorted(set(spec.paper_greedy) - {c.name for c in spec.configs})
    if unknown or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in spec.paper_greedy.values()
    ):
        raise ConfigError(
            f"{where}: paper_greedy maps config names to numbers (unknown: {unknown})"
        )


def _validate_profile(spec: ExperimentSpec, profile: ProfileSpec) -> None:
    where = f"spec {spec.name!r}, profile"
    if not isinstance(profile.key, str) or not profile.key.isidentifier():
        raise ConfigError(f"{where}: key must be an info key name, got {profile.key!r}")
    unknown = sorted(set(profile.configs) - {c.name for c in spec.configs})
    if not profile.configs or unknown:
        raise ConfigError(f"{where}: configs must name configs of the spec (unknown: {unknown})")
    if isinstance(profile.blocks, bool) or not isinstance(profile.blocks, int):
        raise ConfigError(f"{where}: blocks must be an integer")
    if not 1 <= profile.blocks <= 20:
        raise ConfigError(f"{where}: blocks must be from 1 to 20, got {profile.blocks}")
    from matplotlib.colors import is_color_like

    if not isinstance(profile.colors, dict):
        raise ConfigError(f"{where}: colors must be a table of config = colour")
    for name, color in profile.colors.items():
        if name not in profile.configs:
            raise ConfigError(f"{where}: colors names {name!r}, which the profile does not draw")
        if not isinstance(color, str) or not is_color_like(color):
            raise ConfigError(f"{where}: colors: {color!r} is not a colour")


def _validate_style(where: str, config: ConfigSpec) -> None:
    """Plot styles are checked when the spec loads, not when the report draws them."""
    from matplotlib.colors import is_color_like

    if config.color is not None and not is_color_like(config.color):
        raise ConfigError(f"{where}: config {config.name!r}: {config.color!r} is not a colour")
    if config.linestyle is not None and config.linestyle not in LINESTYLES:
        raise ConfigError(
            f"{where}: config {config.name!r}: linestyle must be one of {list(LINESTYLES)}"
        )


def _validate_agent_options(spec: ExperimentSpec) -> None:
    """Every config's components and parameters, checked now rather than inside its trials."""
    from geql import registry
    from geql.api import choose, resolve_parameters

    where = f"spec {spec.name!r}"
    if spec.featurizer is not None and spec.featurizer not in registry.names("featurizer"):
        raise ConfigError(
            f"{where}: unknown featurizer {spec.featurizer!r}; "
            f"choose one of {list(registry.names('featurizer'))}"
        )
    taken: set[str] = {"preset"}
    for c in spec.configs:
        options = spec.agent_options(c)
        preset = options.pop("preset", "geql")
        choice = choose(c.approximator, c.exploration, spec.featurizer)
        resolve_parameters(choice, preset, options, where=f"{where}, config {c.name!r}")
        taken |= choice.accepted()
    unused = sorted(set(spec.agent_kwargs) - taken)
    if unused:
        raise ConfigError(f"{where}: agent_kwargs {unused} are taken by none of its configs")


def _validate_claim(spec: ExperimentSpec, claim: ClaimSpec) -> None:
    where = f"spec {spec.name!r}, claim {claim.id!r}"
    names = {c.name for c in spec.configs}
    if claim.kind not in CLAIM_KINDS:
        raise ConfigError(f"{where}: kind {claim.kind!r} is not one of {CLAIM_KINDS}")
    if claim.metric not in CLAIM_METRICS:
        raise ConfigError(f"{where}: metric {claim.metric!r} is not one of {CLAIM_METRICS}")
    if not 0.0 < claim.alpha < 1.0:
        raise ConfigError(f"{where}: alpha must be in (0, 1), got {claim.alpha}")
    if isinstance(claim.from_episode, bool) or not isinstance(claim.from_episode, int):
        raise ConfigError(f"{where}: from_episode must be an integer, got {claim.from_episode!r}")
    if claim.from_episode < 0 or (claim.from_episode and claim.kind != "learns"):
        raise ConfigError(f"{where}: from_episode must be >= 0 and only on 'learns' claims")
    if claim.kind in CONFIG_CLAIMS:
        if not claim.configs or claim.pairs:
            raise ConfigError(f"{where}: kind {claim.kind!r} takes 'configs' and no 'pairs'")
        used = set(claim.configs)
    else:
        if not claim.pairs or claim.configs:
            raise ConfigError(f"{where}: kind {claim.kind!r} takes 'pairs' and no 'configs'")
        used = {name for pair in claim.pairs for name in pair}
    unknown = sorted(used - names)
    if unknown:
        raise ConfigError(f"{where}: unknown configs {unknown}")


def spec_from_dict(data: dict[str, Any]) -> ExperimentSpec:
    """Build a spec from TOML-shaped data; a ``grid`` table expands to ``approx-exploration``.

    ``grid = {approximators = [...], explorations = [...]}`` adds one config per pair, named
    ``"<approximator>-<exploration>"``, before any explicit ``[[configs]]``. An optional
    ``[grid.agent_kwargs.<approximator>]`` table gives that approximator's configs extra
    ``make_agent`` keyword arguments (e.g. the booster's ``window``).
    """
    data = dict(data)
    known = {f for f in ExperimentSpec.__dataclass_fields__} | {"grid"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(f"spec {data.get('name')!r}: unknown keys {unknown}")
    try:
        configs = []
        grid = data.pop("grid", None)
        if grid:
            per_approximator = grid.get("agent_kwargs", {})
            unknown_grid = sorted(set(per_approximator) - set(grid["approximators"]))
            if unknown_grid:
                raise ConfigError(
                    f"spec {data.get('name')!r}: grid.agent_kwargs names approximators "
                    f"{unknown_grid} that are not in the grid"
                )
            for approximator in grid["approximators"]:
                for exploration in grid["explorations"]:
                    configs.append(
                        ConfigSpec(
                            f"{approximator}-{exploration}",
                            approximator,
                            exploration,
                            agent_kwargs=dict(per_approximator.get(approximator, {})),
                        )
                    )
        for raw in data.pop("configs", []):
            raw = dict(raw)
            raw.setdefault("exploration", None)
            configs.append(ConfigSpec(**raw))
        claims = []
        for raw in data.pop("claims", []):
            raw = dict(raw)
            raw["pairs"] = tuple(tuple(p) for p in raw.get("pairs", ()))
            raw["configs"] = tuple(raw.get("configs", ()))
            if any(len(p) != 2 for p in raw["pairs"]):
                raise ConfigError(f"claim {raw.get('id')!r}: each pair needs two config names")
            claims.append(ClaimSpec(**raw))
        scales = {k: Scale(**v) for k, v in data.pop("scales", {}).items()}
        if data.get("step_info") is not None:
            data["step_info"] = tuple(data["step_info"])
        if data.get("profile") is not None:
            raw = dict(data["profile"])
            raw["configs"] = tuple(raw.get("configs", ()))
            data["profile"] = ProfileSpec(**raw)
        return ExperimentSpec(configs=tuple(configs), claims=tuple(claims), scales=scales, **data)
    except (TypeError, KeyError, AttributeError, ValueError) as error:
        if isinstance(error, ConfigError):
            raise
        raise ConfigError(f"spec {data.get('name')!r} is malformed: {error}") from error


def available_specs() -> list[str]:
    """Names of the specs shipped with geql, sorted."""
    folder = resources.files("geql.experiments") / "specs"
    return sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_spec(name_or_path: str | Path) -> ExperimentSpec:
    """Load a shipped spec by name (``"blackjack"``) or any spec file by path."""
    path = Path(name_or_path)
    if path.suffix == ".toml" and path.is_file():
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError as error:
            raise ConfigError(f"spec {str(name_or_path)!r} is not UTF-8 text ({error})") from error
    else:
        resource = resources.files("geql.experiments") / "specs" / f"{name_or_path}.toml"
        if not resource.is_file():
            raise ConfigError(
                f"unknown spec {str(name_or_path)!r}; available: {', '.join(available_specs())}"
            )
        text = resource.read_text()
    try:
        return spec_from_dict(tomllib.loads(text))
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"spec {str(name_or_path)!r} is not valid TOML: {error}") from error
