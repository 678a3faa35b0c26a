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

import dataclasses
import hashlib
import json
import tomllib
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import geql.envs  # noqa: F401  (registers the geql/ ids, which specs name)
from geql.api import options_taken
from geql.config import non_defaults
from geql.errors import ConfigError
from geql.experiments.spec_fields import (
    MAX_DEPTH,
    build,
    check_types,
    entries,
    entry_where,
    field_types,
    table,
    tuples,
)
from geql.experiments.spec_rules import (
    CLAIM_KINDS,
    CLAIM_METRICS,
    CONFIG_CLAIMS,
    LINESTYLES,
    check_env_registered,
    resolve_config,
    validate_spec,
)

__all__ = [
    "CLAIM_KINDS",
    "CLAIM_METRICS",
    "CONFIG_CLAIMS",
    "LINESTYLES",
    "MAX_DEPTH",
    "RESULTS_FORMAT",
    "SCALES",
    "ClaimSpec",
    "ConfigSpec",
    "ExperimentSpec",
    "GameSpec",
    "ProfileSpec",
    "Scale",
    "available_specs",
    "check_env_registered",
    "load_spec",
    "spec_from_dict",
]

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
    # The game of the spec's games axis this config plays (None: the spec has no games).
    game: str | None = None
    # This config's featurizer, over the spec's (a featurizer study in one spec).
    featurizer: str | None = None

    def base_name(self) -> str:
        """The config's name without its game's prefix: the same config across games."""
        prefix = f"{self.game}."
        if self.game is not None and self.name.startswith(prefix):
            return self.name[len(prefix) :]
        return self.name


@dataclass(frozen=True)
class Scale:
    """How big a run is: trials per configuration, and episodes or env steps per trial.

    ``steps``: each trial learns for that many env steps (``learn(total_timesteps=...)``), and
    its file holds however many episodes that took; give it or ``episodes``, not both.
    """

    trials: int
    episodes: int | None = None
    steps: int | None = None


@dataclass(frozen=True)
class GameSpec:
    """One game of a spec's games axis: a name (a prefix of config names), an env id.

    ``reference``: a published return the report normalises this game's returns by (the
    spec's ``reference_label`` says whose), for the IQM over games.
    """

    name: str
    env_id: str
    reference: float | None = None
    label: str | None = None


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
    configs: tuple[ConfigSpec, ...]
    scales: dict[str, Scale]
    seed: int
    env_id: str = ""  # one env for every config; or a games axis (``games``) instead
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
    # The games axis: every config runs on every game (see spec_from_dict).
    games: tuple[GameSpec, ...] = ()
    # Whose returns the games' ``reference`` numbers are, with the source, for the report.
    reference_label: str = ""

    def __post_init__(self) -> None:
        validate_spec(self)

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
        shared = options_taken(
            config.approximator, config.exploration, self.agent_kwargs, self.featurizer_for(config)
        )
        return shared | config.agent_kwargs

    def featurizer_for(self, config: ConfigSpec) -> str | None:
        """The featurizer ``config``'s trials use: its own ``featurizer``, else the spec's."""
        return config.featurizer or self.featurizer

    def env_for(self, config: ConfigSpec) -> str:
        """The env id ``config``'s trials play: its game's, else the spec's."""
        if config.game is not None:
            for game in self.games:
                if game.name == config.game:
                    return game.env_id
        return self.env_id

    def env_ids(self) -> list[str]:
        """Every env id the spec's trials play, each once, in order."""
        return list(dict.fromkeys(self.env_for(c) for c in self.configs))

    def game(self, name: str) -> GameSpec:
        """The game called ``name``."""
        for game in self.games:
            if game.name == name:
                return game
        raise ConfigError(f"spec {self.name!r} has no game {name!r}")

    def scale(self, name: str) -> Scale:
        """The scale called ``name`` (``quick`` or ``paper``)."""
        if name not in self.scales:
            raise ConfigError(
                f"spec {self.name!r} has no scale {name!r}; it has {sorted(self.scales)}"
            )
        return self.scales[name]

    def results_identity(self, episodes: int | None, steps: int | None = None) -> dict[str, Any]:
        """What a trial's numbers depend on (see the module docstring); hashed by ``spec_hash``.

        The budget is ``episodes`` per trial or, with ``steps``, env steps per trial. Keys that
        came after the first results (a step budget, a config's game or featurizer) appear only
        when used, so the hashes of specs without them never moved.
        """
        budget = {"episodes": episodes} if steps is None else {"steps": steps}
        return {
            "results_format": RESULTS_FORMAT,
            "env_id": self.env_id,
            "env_kwargs": self.env_kwargs,
            "featurizer": self.featurizer,
            "seed": self.seed,
            **budget,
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
                    **({"game": c.game, "env_id": self.env_for(c)} if c.game else {}),
                    **({"featurizer": c.featurizer} if c.featurizer else {}),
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
        _, params = resolve_config(self, config, f"config {config.name!r}")
        resolved: dict[str, Any] = {}
        for value in params.values():
            resolved |= non_defaults(value)
        return json.loads(json.dumps(resolved, sort_keys=True, default=str))

    def spec_hash(self, episodes: int | None, steps: int | None = None) -> str:
        """SHA-256 (hex) of the canonical JSON of :meth:`results_identity`."""
        identity = self.results_identity(episodes, steps)
        canonical = json.dumps(identity, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict that :func:`spec_from_dict` turns back into an equal spec."""
        data = asdict(self)
        data["configs"] = [asdict(c) for c in self.configs]
        data["claims"] = [asdict(c) for c in self.claims]
        data["profile"] = asdict(self.profile) if self.profile is not None else None
        data["scales"] = {k: asdict(v) for k, v in self.scales.items()}
        data["games"] = [asdict(g) for g in self.games]
        return data


# -- loading: TOML-shaped data to the dataclasses ---------------------------------------------

# A [grid] table: approximators x explorations, with optional options per approximator.
_GRID_HINTS: dict[str, Any] = {
    "approximators": tuple[str, ...],
    "explorations": tuple[str, ...],
    "agent_kwargs": dict[str, dict[str, Any]],
}


def _grid_configs(where: str, grid: Any) -> list[ConfigSpec]:
    where = f"{where}, grid"
    grid = table(where, grid, _GRID_HINTS, ("approximators", "explorations"))
    grid = {k: tuples(v, _GRID_HINTS[k]) for k, v in grid.items()}
    check_types(where, grid, _GRID_HINTS)
    per_approximator = grid.get("agent_kwargs", {})
    unknown_grid = sorted(set(per_approximator) - set(grid["approximators"]))
    if unknown_grid:
        raise ConfigError(
            f"{where}: agent_kwargs names approximators {unknown_grid} that are not in the grid"
        )
    return [
        ConfigSpec(
            f"{approximator}-{exploration}",
            approximator,
            exploration,
            agent_kwargs=dict(per_approximator.get(approximator, {})),
        )
        for approximator in grid["approximators"]
        for exploration in grid["explorations"]
    ]


def _per_game(configs: list[ConfigSpec], games: tuple[GameSpec, ...]) -> list[ConfigSpec]:
    """Each config without a game, once per game (``<game>.<config>``); the others as they are.

    Game-major, so a game's configs sit together; a config that names its ``game`` (a spec
    written back from a manifest has only such configs) plays that game alone.
    """
    if not games:
        return configs
    ungamed = [c for c in configs if c.game is None]
    expanded = [
        dataclasses.replace(c, name=f"{game.name}.{c.name}", game=game.name)
        for game in games
        if isinstance(game.name, str)
        for c in ungamed
    ]
    return expanded + [c for c in configs if c.game is not None]


def spec_from_dict(data: dict[str, Any], source: str | None = None) -> ExperimentSpec:
    """Build a spec from TOML-shaped data; a ``grid`` table expands to ``approx-exploration``.

    ``grid = {approximators = [...], explorations = [...]}`` adds one config per pair, named
    ``"<approximator>-<exploration>"``, before any explicit ``[[configs]]``. An optional
    ``[grid.agent_kwargs.<approximator>]`` table gives that approximator's configs extra
    ``make_agent`` keyword arguments (e.g. the booster's ``window``).

    ``[[games]]`` (``name``, ``env_id``, optional ``reference`` and ``label``) is a games axis
    in place of ``env_id``: every config (from the grid or ``[[configs]]``) runs on every game,
    as ``<game>.<config>`` with its ``game`` set; a config that names its ``game`` plays that
    one only.

    Parameters
    ----------
    data
        The parsed TOML (or a results manifest's JSON ``spec``).
    source
        Where ``data`` came from (a path), to name the spec by when it has no usable name.

    Raises
    ------
    ConfigError
        One line naming the spec, the entry (config, claim, scale...) and the key: an unknown
        or missing key, a value of the wrong type, or any rule of the spec broken.
    """
    name = data.get("name") if isinstance(data, dict) else None
    if isinstance(name, str) and name:
        where = f"spec {name!r}"
    else:
        where = f"spec {source!r}" if source is not None else "spec"
    hints = field_types(ExperimentSpec)
    games_given = isinstance(data, dict) and "games" in data
    required = ["name", "title", "seed"] + ([] if games_given else ["env_id"])
    data = table(where, data, [*hints, "grid"], required)
    configs = _grid_configs(where, data.pop("grid")) if "grid" in data else []
    for index, raw in enumerate(entries(where, data.pop("configs", []), "configs")):
        at = entry_where(where, "config", raw, "name", index)
        # rmax explores by construction: a config of it leaves exploration out.
        configs.append(build(ConfigSpec, at, raw, optional=("exploration",)))
    claims = [
        build(ClaimSpec, entry_where(where, "claim", raw, "id", index), raw)
        for index, raw in enumerate(entries(where, data.pop("claims", []), "claims"))
    ]
    scales = table(f"{where}: scales", data.pop("scales", {}), SCALES)
    scales = {k: build(Scale, f"{where}, scale {k!r}", v) for k, v in scales.items()}
    if games_given:
        games = tuple(
            build(GameSpec, entry_where(where, "game", raw, "name", index), raw)
            for index, raw in enumerate(entries(where, data.pop("games"), "games"))
        )
        data["games"] = games
        configs = _per_game(configs, games)
    if data.get("profile") is not None:
        data["profile"] = build(ProfileSpec, f"{where}, profile", data["profile"])
    data = {k: tuples(v, hints[k]) for k, v in data.items()}
    return ExperimentSpec(configs=tuple(configs), claims=tuple(claims), scales=scales, **data)


def available_specs() -> list[str]:
    """Names of the specs shipped with geql, sorted."""
    folder = resources.files("geql.experiments") / "specs"
    return sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_spec(name_or_path: str | Path) -> ExperimentSpec:
    """Load a shipped spec by name (``"blackjack"``) or any spec file by path.

    Loading reads and checks data only: nothing the file names is imported or run.

    Raises
    ------
    ConfigError
        One line naming the spec: not UTF-8, not TOML, nested too deeply, or invalid.
    """
    source = str(name_or_path)
    path = Path(name_or_path)
    # "utf-8-sig" drops a byte-order mark, which editors on Windows write and TOML refuses.
    if path.suffix == ".toml" and path.is_file():
        try:
            text = path.read_text(encoding="utf-8-sig")
        except UnicodeDecodeError as error:
            raise ConfigError(f"spec {source!r} is not UTF-8 text ({error})") from error
    else:
        resource = resources.files("geql.experiments") / "specs" / f"{name_or_path}.toml"
        if not resource.is_file():
            raise ConfigError(f"unknown spec {source!r}; available: {', '.join(available_specs())}")
        text = resource.read_text(encoding="utf-8-sig")
    try:
        data = tomllib.loads(text)
    except RecursionError:
        # tomllib parses nested arrays and inline tables recursively.
        raise ConfigError(
            f"spec {source!r} nests arrays or tables too deeply to read "
            f"(a value may nest at most {MAX_DEPTH} deep)"
        ) from None
    except ValueError as error:  # TOMLDecodeError, or an integer too long to convert
        raise ConfigError(f"spec {source!r} is not valid TOML: {error}") from error
    return spec_from_dict(data, source)
