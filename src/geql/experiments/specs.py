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

import difflib
import hashlib
import json
import math
import reprlib
import tomllib
from dataclasses import MISSING, asdict, dataclass, field, fields
from importlib import resources
from pathlib import Path
from types import UnionType
from typing import Any, Union, get_args, get_origin, get_type_hints

import gymnasium as gym

import geql.envs  # noqa: F401  (registers the geql/ ids, which specs name)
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


LINESTYLES = ("-", "--", "-.", ":", "solid", "dashed", "dashdot", "dotted")
# How deep arrays and tables may nest inside a spec value (env_kwargs, agent_kwargs): far beyond
# any real option, far below what would exhaust Python's stack when the spec is hashed or written
# as JSON (a results manifest) or when an error message shows the value.
MAX_DEPTH = 32
# TOML's integers are 64-bit; a longer one is refused rather than carried into NumPy seeds,
# counts and error messages (Python will not even print an integer of more than 4,300 digits).
_INT_RANGE = range(-(2**63), 2**63)
# Error messages show at most this much of a value the user wrote.
_SHOWN = reprlib.Repr()
_SHOWN.maxstring = _SHOWN.maxother = 60
_SHOWN.maxlevel = 3


def _shown(value: Any) -> str:
    """``repr(value)``, cut short: a message stays one readable line whatever the spec holds."""
    return _SHOWN.repr(value)


def _plain(value: Any) -> bool:
    """Whether ``value`` is plain data: strings, numbers, booleans, arrays and tables of them.

    Iterative, so depth is counted rather than recursed into; TOML's dates and times are not
    plain (a spec is written back as JSON, and no option of geql's takes one).
    """
    stack = [(value, 0)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict | list | tuple):
            if depth >= MAX_DEPTH:
                return False
            if isinstance(item, dict):
                if not all(isinstance(key, str) for key in item):
                    return False
                item = item.values()
            stack.extend((child, depth + 1) for child in item)
        elif isinstance(item, bool | str | float) or item is None:
            continue
        elif not isinstance(item, int) or item not in _INT_RANGE:
            return False
    return True


def _matches(value: Any, hint: Any) -> bool:
    """Whether ``value`` is of the type annotation ``hint`` (the spec dataclasses' field types).

    Strict where TOML is loose about nothing but Python is: a bool is not an int, a string is
    never a bool, an int is a float (TOML's ``alpha = 1``), floats are finite.
    """
    origin, args = get_origin(hint), get_args(hint)
    if hint is Any:
        return _plain(value)
    if origin in (UnionType, Union):
        return any(_matches(value, option) for option in args)
    if hint is type(None):
        return value is None
    if hint is bool:
        return isinstance(value, bool)
    if hint is str:
        return isinstance(value, str)
    if isinstance(value, bool):
        return False
    if hint is int:
        return isinstance(value, int) and value in _INT_RANGE
    if hint is float:
        if isinstance(value, int):
            return value in _INT_RANGE
        return isinstance(value, float) and math.isfinite(value)
    if origin is dict:
        return isinstance(value, dict) and all(
            _matches(k, args[0]) and _matches(v, args[1]) for k, v in value.items()
        )
    if origin is tuple:
        if not isinstance(value, tuple):
            return False
        if args[1:] == (Ellipsis,):
            return all(_matches(item, args[0]) for item in value)
        return len(value) == len(args) and all(map(_matches, value, args))
    return isinstance(value, hint)  # one of this module's dataclasses


def _describe(hint: Any, plural: bool = False) -> str:
    """``hint`` in the spec's terms: ``'a list of strings'``, ``'true or false'``."""
    words = {
        str: ("a string", "strings"),
        bool: ("true or false", "booleans"),
        int: ("an integer", "integers"),
        float: ("a finite number", "finite numbers"),
        Any: (f"plain data (no dates or times, nested at most {MAX_DEPTH} deep)",) * 2,
    }
    if hint in words:
        return words[hint][plural]
    origin, args = get_origin(hint), get_args(hint)
    if origin in (UnionType, Union):  # TOML has no null: an optional field is left out
        return " or ".join(_describe(h, plural) for h in args if h is not type(None))
    if origin is dict:
        return ("tables" if plural else "a table") + f" of {_describe(args[1], True)}"
    if origin is tuple:
        # Every tuple field holds one type: tuple[str, ...] or a pair, tuple[str, str].
        count = "" if args[1:] == (Ellipsis,) else f"{len(args)} "
        return ("lists" if plural else "a list") + f" of {count}{_describe(args[0], True)}"
    return "tables" if plural else "a table"


def _check_types(where: str, values: dict[str, Any], hints: dict[str, Any]) -> None:
    """Each of ``values`` against its type in ``hints``: one message naming the field."""
    for name, hint in hints.items():
        if name in values and not _matches(values[name], hint):
            raise ConfigError(
                f"{where}: {name} must be {_describe(hint)}, got {_shown(values[name])}"
            )


def _check_fields(where: str, instance: Any) -> None:
    """Every field of a spec dataclass against its annotation (one mechanism for all five)."""
    values = {name: getattr(instance, name) for name in _HINTS[type(instance)]}
    _check_types(where, values, _HINTS[type(instance)])


def _label(value: Any) -> str:
    """How a message names a spec, config or claim: its name, or what stands in its place."""
    return repr(value) if isinstance(value, str) else _shown(value)


def _duplicate(items: Any) -> Any:
    """The first item of ``items`` that repeats an earlier one, else ``None``."""
    seen: list[Any] = []
    for item in items:
        if item in seen:
            return item
        seen.append(item)
    return None


def _check_env_id(where: str, env_id: str) -> None:
    """A spec names an environment by its id, never by code.

    ``gym.make("pkg.module:Env-v0")`` imports ``pkg.module`` before looking the id up, so a
    spec, a file anyone may hand over, could otherwise run any importable module. Whether the id
    is registered is checked where an env is made (:func:`check_env_registered`), so a report
    on a custom env's results needs no registration.
    """
    if ":" in env_id:
        raise ConfigError(
            f"{where}: env_id {env_id!r} names a module ('module:id'), which Gymnasium would "
            "import: a spec never runs code; register the env in code (gymnasium.register) "
            "and name its id"
        )


def check_env_registered(spec: ExperimentSpec) -> None:
    """A ConfigError unless the spec's env id is registered: else every trial would fail."""
    if spec.env_id not in gym.registry:
        close = difflib.get_close_matches(spec.env_id, list(gym.registry), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ConfigError(
            f"spec {_label(spec.name)}: env_id {spec.env_id!r} is not a registered Gymnasium "
            f"environment{hint}"
        )


def _validate(spec: ExperimentSpec) -> None:
    where = f"spec {_label(spec.name)}"
    _check_fields(where, spec)
    if not spec.name or not spec.name.replace("-", "").replace("_", "").isalnum():
        raise ConfigError(f"{where}: name must be letters, digits, '-' or '_'")
    _check_env_id(where, spec.env_id)
    for c in spec.configs:
        _check_fields(f"{where}, config {_label(c.name)}", c)
    for scale_name, scale in spec.scales.items():
        _check_fields(f"{where}, scale {scale_name!r}", scale)
    for claim in spec.claims:
        _check_fields(f"{where}, claim {_label(claim.id)}", claim)
    if spec.profile is not None:
        _check_fields(f"{where}, profile", spec.profile)
    if not spec.configs:
        raise ConfigError(f"{where}: needs at least one config")
    names = [c.name for c in spec.configs]
    if len(set(names)) != len(names):
        raise ConfigError(f"{where}: config names must be unique, got {names}")
    for c in spec.configs:
        # A config's name is a folder of the results: one path part, shown on one line.
        if not c.name or not c.name.isprintable() or c.name.startswith(".") or "/" in c.name:
            raise ConfigError(f"{where}: config name {c.name!r} is not a valid folder name")
        if "\\" in c.name:
            raise ConfigError(f"{where}: config name {c.name!r} is not a valid folder name")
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
    if spec.seed < 0:
        raise ConfigError(f"{where}: seed must be a non-negative int, got {spec.seed!r}")
    if spec.last_k < 1:
        raise ConfigError(f"{where}: last_k must be >= 1, got {spec.last_k}")
    if spec.step_info is not None:
        if not all(k.isidentifier() for k in spec.step_info):
            raise ConfigError(f"{where}: step_info must be a list of info key names")
        if _duplicate(spec.step_info) is not None:
            raise ConfigError(f"{where}: step_info lists {_duplicate(spec.step_info)!r} twice")
    _validate_agent_options(spec)
    ids = [claim.id for claim in spec.claims]
    if _duplicate(ids) is not None:
        raise ConfigError(f"{where}: claim ids must be unique; {_duplicate(ids)!r} is used twice")
    for claim in spec.claims:
        _validate_claim(spec, claim)
    if spec.profile is not None:
        _validate_profile(spec, spec.profile)
    if spec.greedy_episodes is not None and not 1 <= spec.greedy_episodes <= 100_000:
        raise ConfigError(f"{where}: greedy_episodes must be an integer from 1 to 100000")
    unknown = sorted(set(spec.paper_greedy) - {c.name for c in spec.configs})
    if unknown:
        raise ConfigError(
            f"{where}: paper_greedy maps config names to numbers (unknown: {unknown})"
        )


def _validate_profile(spec: ExperimentSpec, profile: ProfileSpec) -> None:
    where = f"spec {spec.name!r}, profile"
    if not profile.key.isidentifier():
        raise ConfigError(f"{where}: key must be an info key name, got {profile.key!r}")
    unknown = sorted(set(profile.configs) - {c.name for c in spec.configs})
    if not profile.configs or unknown:
        raise ConfigError(f"{where}: configs must name configs of the spec (unknown: {unknown})")
    if _duplicate(profile.configs) is not None:
        raise ConfigError(f"{where}: configs lists {_duplicate(profile.configs)!r} twice")
    if not 1 <= profile.blocks <= 20:
        raise ConfigError(f"{where}: blocks must be from 1 to 20, got {profile.blocks}")
    from matplotlib.colors import is_color_like

    for name, color in profile.colors.items():
        if name not in profile.configs:
            raise ConfigError(f"{where}: colors names {name!r}, which the profile does not draw")
        if not is_color_like(color):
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
    from geql.api import choose, resolve_parameters

    where = f"spec {spec.name!r}"
    # Names are only ever looked up in geql's registry, never imported ("module:attr").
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
    if claim.from_episode < 0 or (claim.from_episode and claim.kind != "learns"):
        raise ConfigError(f"{where}: from_episode must be >= 0 and only on 'learns' claims")
    if claim.kind in CONFIG_CLAIMS:
        if not claim.configs or claim.pairs:
            raise ConfigError(f"{where}: kind {claim.kind!r} takes 'configs' and no 'pairs'")
        used = set(claim.configs)
        if _duplicate(claim.configs) is not None:
            raise ConfigError(f"{where}: configs lists {_duplicate(claim.configs)!r} twice")
    else:
        if not claim.pairs or claim.configs:
            raise ConfigError(f"{where}: kind {claim.kind!r} takes 'pairs' and no 'configs'")
        used = {name for pair in claim.pairs for name in pair}
        for a, b in claim.pairs:
            if a == b:
                raise ConfigError(f"{where}: pair [{a!r}, {b!r}] compares {a!r} with itself")
        if _duplicate(claim.pairs) is not None:
            raise ConfigError(f"{where}: pairs lists {list(_duplicate(claim.pairs))} twice")
    unknown = sorted(used - names)
    if unknown:
        raise ConfigError(f"{where}: unknown configs {unknown}")


# -- loading: TOML-shaped data to the dataclasses ---------------------------------------------

_HINTS: dict[type, dict[str, Any]] = {
    cls: get_type_hints(cls) for cls in (ExperimentSpec, ConfigSpec, ClaimSpec, ProfileSpec, Scale)
}
# A [grid] table: approximators x explorations, with optional options per approximator.
_GRID_HINTS: dict[str, Any] = {
    "approximators": tuple[str, ...],
    "explorations": tuple[str, ...],
    "agent_kwargs": dict[str, dict[str, Any]],
}


def _required(cls: type) -> list[str]:
    """The fields of dataclass ``cls`` without a default."""
    return [
        f.name
        for f in fields(cls)
        if f.default is MISSING and f.default_factory is MISSING  # type: ignore[misc]
    ]


def _table(where: str, raw: Any, known: Any, required: Any = ()) -> dict[str, Any]:
    """``raw`` as a dict with only ``known`` keys and every ``required`` one, or one message."""
    if not isinstance(raw, dict):
        raise ConfigError(f"{where} must be a table, got {_shown(raw)}")
    unknown = sorted(set(raw) - set(known))
    if unknown:
        close = [m for k in unknown for m in difflib.get_close_matches(k, known, n=1)]
        hint = f" (did you mean {', '.join(repr(m) for m in close)}?)" if close else ""
        raise ConfigError(
            f"{where} has unknown keys {unknown}{hint}; expected one of {sorted(known)}"
        )
    missing = [k for k in required if k not in raw]
    if missing:
        raise ConfigError(f"{where} is missing required keys {missing}")
    return dict(raw)


def _tuples(value: Any, hint: Any) -> Any:
    """TOML's (and JSON's) arrays as the tuples ``hint`` declares; anything else as it is."""
    origin, args = get_origin(hint), get_args(hint)
    if origin in (UnionType, Union):
        for option in args:
            if get_origin(option) is tuple:
                return _tuples(value, option)
        return value
    if origin is not tuple or not isinstance(value, list):
        return value
    if args[1:] == (Ellipsis,):
        return tuple(_tuples(item, args[0]) for item in value)
    if len(value) != len(args):
        return tuple(value)  # the wrong length: the type check names it
    return tuple(map(_tuples, value, args))


def _build(cls: type, where: str, raw: Any, optional: tuple[str, ...] = ()) -> Any:
    """An instance of the spec dataclass ``cls`` from a TOML table, keys checked first.

    ``optional`` names fields without a default that a table may leave out (``None`` then).
    """
    hints = _HINTS[cls]
    raw = _table(where, raw, hints, [k for k in _required(cls) if k not in optional])
    values = dict.fromkeys(optional) | {k: _tuples(v, hints[k]) for k, v in raw.items()}
    return cls(**values)


def _entries(where: str, raw: Any, what: str) -> list[Any]:
    if not isinstance(raw, list):
        raise ConfigError(f"{where}: {what} must be an array of tables, got {_shown(raw)}")
    return raw


def _entry_where(where: str, what: str, raw: Any, key: str, index: int) -> str:
    """``spec 'x', config 'a'``, or by position when the entry has no usable name."""
    name = raw.get(key) if isinstance(raw, dict) else None
    return f"{where}, {what} {_label(name) if name is not None else f'number {index + 1}'}"


def _grid_configs(where: str, grid: Any) -> list[ConfigSpec]:
    where = f"{where}, grid"
    grid = _table(where, grid, _GRID_HINTS, ("approximators", "explorations"))
    grid = {k: _tuples(v, _GRID_HINTS[k]) for k, v in grid.items()}
    _check_types(where, grid, _GRID_HINTS)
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


def spec_from_dict(data: dict[str, Any], source: str | None = None) -> ExperimentSpec:
    """Build a spec from TOML-shaped data; a ``grid`` table expands to ``approx-exploration``.

    ``grid = {approximators = [...], explorations = [...]}`` adds one config per pair, named
    ``"<approximator>-<exploration>"``, before any explicit ``[[configs]]``. An optional
    ``[grid.agent_kwargs.<approximator>]`` table gives that approximator's configs extra
    ``make_agent`` keyword arguments (e.g. the booster's ``window``).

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
    hints = _HINTS[ExperimentSpec]
    data = _table(where, data, [*hints, "grid"], ["name", "title", "env_id", "seed"])
    configs = _grid_configs(where, data.pop("grid")) if "grid" in data else []
    for index, raw in enumerate(_entries(where, data.pop("configs", []), "configs")):
        at = _entry_where(where, "config", raw, "name", index)
        # rmax explores by construction: a config of it leaves exploration out.
        configs.append(_build(ConfigSpec, at, raw, optional=("exploration",)))
    claims = [
        _build(ClaimSpec, _entry_where(where, "claim", raw, "id", index), raw)
        for index, raw in enumerate(_entries(where, data.pop("claims", []), "claims"))
    ]
    scales = _table(f"{where}: scales", data.pop("scales", {}), SCALES)
    scales = {k: _build(Scale, f"{where}, scale {k!r}", v) for k, v in scales.items()}
    if data.get("profile") is not None:
        data["profile"] = _build(ProfileSpec, f"{where}, profile", data["profile"])
    data = {k: _tuples(v, hints[k]) for k, v in data.items()}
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
