"""The rules a spec must follow beyond its fields' types, checked when it is built.

Every config's components and parameters are resolved here as ``make_agent`` would resolve them
(:func:`resolve_config`, the one place a config's preset is chosen), so a typo fails when the
spec loads, before any trial. The spec is read through its attributes only:
:mod:`geql.experiments.specs` calls these rules from its dataclasses and sits above this module.
"""

from __future__ import annotations

import difflib
from typing import TYPE_CHECKING, Any

import gymnasium as gym

from geql import registry
from geql.api import Choice, choose, resolve_parameters
from geql.envs import register_on_demand
from geql.errors import ConfigError, EnvironmentMismatchError
from geql.experiments.spec_fields import check_fields, duplicate, label
from geql.presets import DEFAULT_PRESET

if TYPE_CHECKING:  # annotations only: the spec dataclasses call these rules
    from geql.experiments.specs import ClaimSpec, ConfigSpec, ExperimentSpec, ProfileSpec, Scale

CLAIM_KINDS = ("greater", "no_difference", "learns", "positive")
# The kinds that name configs, not pairs.
CONFIG_CLAIMS = ("learns", "positive")
CLAIM_METRICS = ("run_mean", "last_mean")
LINESTYLES = ("-", "--", "-.", ":", "solid", "dashed", "dashdot", "dotted")


def resolve_config(
    spec: ExperimentSpec, config: ConfigSpec, where: str
) -> tuple[Choice, dict[str, Any]]:
    """``config``'s components and their parameters, resolved as ``make_agent`` resolves them.

    The config's preset (``preset`` in its options, else geql's default), then the spec's
    options its components take, then its own; a ConfigError naming ``where`` if any is wrong.
    """
    options = dict(spec.agent_options(config))
    preset = options.pop("preset", DEFAULT_PRESET)
    choice = choose(config.approximator, config.exploration, spec.featurizer)
    return choice, resolve_parameters(choice, preset, options, where)


def check_env_id(where: str, env_id: str) -> None:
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
    """A ConfigError unless the spec's env ids are registered: else every trial would fail."""
    for env_id in spec.env_ids():
        try:
            register_on_demand(env_id)
        except EnvironmentMismatchError as error:
            raise ConfigError(f"spec {label(spec.name)}: {error}") from error
        if env_id not in gym.registry:
            close = difflib.get_close_matches(env_id, list(gym.registry), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(
                f"spec {label(spec.name)}: env_id {env_id!r} is not a registered Gymnasium "
                f"environment{hint}"
            )


def validate_spec(spec: ExperimentSpec) -> None:
    """Every rule of a spec, in a fixed order: the first broken one is the message."""
    where = f"spec {label(spec.name)}"
    _check_all_fields(where, spec)
    if not spec.configs:
        raise ConfigError(f"{where}: needs at least one config")
    validate_games(where, spec)
    names = [c.name for c in spec.configs]
    if len(set(names)) != len(names):
        raise ConfigError(f"{where}: config names must be unique, got {names}")
    for c in spec.configs:
        _validate_config(where, c)
    if not spec.scales:
        raise ConfigError(f"{where}: needs at least one scale")
    for scale_name, scale in spec.scales.items():
        validate_scale(where, scale_name, scale)
    if spec.seed < 0:
        raise ConfigError(f"{where}: seed must be a non-negative int, got {spec.seed!r}")
    if spec.last_k < 1:
        raise ConfigError(f"{where}: last_k must be >= 1, got {spec.last_k}")
    if spec.step_info is not None:
        if not all(k.isidentifier() for k in spec.step_info):
            raise ConfigError(f"{where}: step_info must be a list of info key names")
        if duplicate(spec.step_info) is not None:
            raise ConfigError(f"{where}: step_info lists {duplicate(spec.step_info)!r} twice")
    validate_agent_options(spec)
    ids = [claim.id for claim in spec.claims]
    if duplicate(ids) is not None:
        raise ConfigError(f"{where}: claim ids must be unique; {duplicate(ids)!r} is used twice")
    for claim in spec.claims:
        validate_claim(spec, claim)
    if spec.profile is not None:
        validate_profile(spec, spec.profile)
    if spec.greedy_episodes is not None and not 1 <= spec.greedy_episodes <= 100_000:
        raise ConfigError(f"{where}: greedy_episodes must be an integer from 1 to 100000")
    unknown = sorted(set(spec.paper_greedy) - {c.name for c in spec.configs})
    if unknown:
        raise ConfigError(
            f"{where}: paper_greedy maps config names to numbers (unknown: {unknown})"
        )


def _check_all_fields(where: str, spec: ExperimentSpec) -> None:
    """The types of the spec's fields and of its entries', then its name and env id."""
    check_fields(where, spec)
    if not spec.name or not spec.name.replace("-", "").replace("_", "").isalnum():
        raise ConfigError(f"{where}: name must be letters, digits, '-' or '_'")
    for game in spec.games:
        check_fields(f"{where}, game {label(game.name)}", game)
    if spec.games and spec.env_id:
        raise ConfigError(f"{where}: give env_id or games, not both")
    if not spec.games and not spec.env_id:
        raise ConfigError(f"{where}: needs an env_id (or a games axis)")
    for env_id in [spec.env_id] if not spec.games else [g.env_id for g in spec.games]:
        check_env_id(where, env_id)
    for c in spec.configs:
        check_fields(f"{where}, config {label(c.name)}", c)
    for scale_name, scale in spec.scales.items():
        check_fields(f"{where}, scale {scale_name!r}", scale)
    for claim in spec.claims:
        check_fields(f"{where}, claim {label(claim.id)}", claim)
    if spec.profile is not None:
        check_fields(f"{where}, profile", spec.profile)


def validate_scale(where: str, name: str, scale: Scale) -> None:
    """A scale's budget: trials, and episodes or env steps per trial."""
    if scale.episodes is None and scale.steps is None:
        raise ConfigError(
            f"{where}, scale {name!r} is missing required keys ['episodes'] (or 'steps')"
        )
    if scale.episodes is not None and scale.steps is not None:
        raise ConfigError(f"{where}: scale {name!r} takes episodes or steps, not both")
    if scale.steps is not None:
        if scale.trials < 1 or scale.steps < 1:
            raise ConfigError(f"{where}: scale {name!r} needs trials >= 1 and steps >= 1")
    elif scale.trials < 1 or scale.episodes < 1:  # type: ignore[operator]
        raise ConfigError(f"{where}: scale {name!r} needs trials >= 1 and episodes >= 1")


def validate_games(where: str, spec: ExperimentSpec) -> None:
    """The games axis: unique names, every config on one of them (or none without games)."""
    names = [g.name for g in spec.games]
    for game in spec.games:
        if not game.name or not game.name.replace("-", "").replace("_", "").isalnum():
            raise ConfigError(
                f"{where}: game name {game.name!r} must be letters, digits, '-' or '_'"
            )
        if game.reference is not None and game.reference == 0:
            raise ConfigError(f"{where}: game {game.name!r}: reference must not be 0")
    if duplicate(names) is not None:
        raise ConfigError(f"{where}: game names must be unique; {duplicate(names)!r} is used twice")
    for c in spec.configs:
        if c.game is not None and c.game not in names:
            raise ConfigError(
                f"{where}: config {c.name!r} names game {c.game!r}, which is not one of the "
                f"spec's games {names}"
            )
        if c.game is None and spec.games:
            raise ConfigError(f"{where}: config {c.name!r} has no game")
    if spec.games and spec.featurizer == "visual":
        raise ConfigError(f"{where}: the visual featurizer's shared system takes one env_id")


def _validate_config(where: str, c: ConfigSpec) -> None:
    """One config's name (a folder of the results), plot style and component names."""
    # A config's name is a folder of the results: one path part, shown on one line.
    if not c.name or not c.name.isprintable() or c.name.startswith(".") or "/" in c.name:
        raise ConfigError(f"{where}: config name {c.name!r} is not a valid folder name")
    if "\\" in c.name:
        raise ConfigError(f"{where}: config name {c.name!r} is not a valid folder name")
    validate_style(where, c)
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


def validate_profile(spec: ExperimentSpec, profile: ProfileSpec) -> None:
    """The per-step figure: an info key, configs of the spec, a few blocks, colours."""
    where = f"spec {spec.name!r}, profile"
    if not profile.key.isidentifier():
        raise ConfigError(f"{where}: key must be an info key name, got {profile.key!r}")
    unknown = sorted(set(profile.configs) - {c.name for c in spec.configs})
    if not profile.configs or unknown:
        raise ConfigError(f"{where}: configs must name configs of the spec (unknown: {unknown})")
    if duplicate(profile.configs) is not None:
        raise ConfigError(f"{where}: configs lists {duplicate(profile.configs)!r} twice")
    if not 1 <= profile.blocks <= 20:
        raise ConfigError(f"{where}: blocks must be from 1 to 20, got {profile.blocks}")
    for name, color in profile.colors.items():
        if name not in profile.configs:
            raise ConfigError(f"{where}: colors names {name!r}, which the profile does not draw")
        if not _is_colour(color):
            raise ConfigError(f"{where}: colors: {color!r} is not a colour")


def validate_style(where: str, config: ConfigSpec) -> None:
    """Plot styles are checked when the spec loads, not when the report draws them."""
    if config.color is not None and not _is_colour(config.color):
        raise ConfigError(f"{where}: config {config.name!r}: {config.color!r} is not a colour")
    if config.linestyle is not None and config.linestyle not in LINESTYLES:
        raise ConfigError(
            f"{where}: config {config.name!r}: linestyle must be one of {list(LINESTYLES)}"
        )


def _is_colour(value: str) -> bool:
    """Whether matplotlib can draw in ``value``."""
    # matplotlib is loaded only once a spec is checked, not by every ``geql`` command.
    from matplotlib.colors import is_color_like

    return bool(is_color_like(value))


def validate_agent_options(spec: ExperimentSpec) -> None:
    """Every config's components and parameters, checked now rather than inside its trials."""
    where = f"spec {spec.name!r}"
    # Names are only ever looked up in geql's registry, never imported ("module:attr").
    named = [(where, spec.featurizer)] + [
        (f"{where}, config {c.name!r}", c.featurizer) for c in spec.configs
    ]
    for at, featurizer in named:
        if featurizer is not None and featurizer not in registry.names("featurizer"):
            raise ConfigError(
                f"{at}: unknown featurizer {featurizer!r}; "
                f"choose one of {list(registry.names('featurizer'))}"
            )
    taken: set[str] = {"preset"}
    for c in spec.configs:
        choice, _ = resolve_config(spec, c, f"{where}, config {c.name!r}")
        taken |= choice.accepted()
    unused = sorted(set(spec.agent_kwargs) - taken)
    if unused:
        raise ConfigError(f"{where}: agent_kwargs {unused} are taken by none of its configs")


def validate_claim(spec: ExperimentSpec, claim: ClaimSpec) -> None:
    """A claim's kind, metric and alpha, and the configs or pairs it names."""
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
        if duplicate(claim.configs) is not None:
            raise ConfigError(f"{where}: configs lists {duplicate(claim.configs)!r} twice")
    else:
        if not claim.pairs or claim.configs:
            raise ConfigError(f"{where}: kind {claim.kind!r} takes 'pairs' and no 'configs'")
        used = {name for pair in claim.pairs for name in pair}
        for a, b in claim.pairs:
            if a == b:
                raise ConfigError(f"{where}: pair [{a!r}, {b!r}] compares {a!r} with itself")
        if duplicate(claim.pairs) is not None:
            raise ConfigError(f"{where}: pairs lists {list(duplicate(claim.pairs))} twice")
    unknown = sorted(used - names)
    if unknown:
        raise ConfigError(f"{where}: unknown configs {unknown}")


# -- loading: TOML-shaped data to the dataclasses ---------------------------------------------
