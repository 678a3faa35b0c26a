"""``make_agent`` and ``load``: look the components up in the registry, validate, build.

Nothing here is specific to a component: every approximator, explorer, agent and featurizer is
a :mod:`geql.registry` entry with a parameter dataclass and a builder.
"""

from __future__ import annotations

import dataclasses
import difflib
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from geql import presets, registry
from geql.agents.base import Agent, check_same_env, read_agent_file, recorded_env
from geql.agents.checks import check_seed
from geql.config import defaults, validate
from geql.errors import ConfigError, CorruptFileError, EnvironmentMismatchError, GeqlError
from geql.featurizers import Featurizer
from geql.presets import DEFAULT_PRESET
from geql.presets import preset as preset_values
from geql.registry import BuildContext, Component

if TYPE_CHECKING:
    from geql.visual_system import VisualSystem

# The names make_agent takes, as registered when geql was imported (registry.methods() and
# registry.names("explorer") see later registrations too).
APPROXIMATORS = registry.methods()
EXPLORATIONS = registry.names("explorer")


@dataclass(frozen=True)
class Choice:
    """The components an agent is made of.

    An agent, for Q-learning an approximator and an explorer, and a featurizer (``None`` when a
    Featurizer instance is passed in).
    """

    method: str
    agent: Component
    approximator: Component | None
    explorer: Component | None
    featurizer: Component | None

    def components(self) -> tuple[Component, ...]:
        """The registered components, featurizer first (the order they are built in)."""
        parts = (self.featurizer, self.agent, self.approximator, self.explorer)
        return tuple(c for c in parts if c is not None)

    def accepted(self) -> frozenset[str]:
        """Every parameter one of the components takes."""
        return frozenset().union(*(c.param_names() for c in self.components()))

    def describe(self) -> str:
        """``'booster with iauu'``, ``'rmax'``: how error messages name the choice."""
        return self.method if self.explorer is None else f"{self.method} with {self.explorer.name}"

    @property
    def discrete_states(self) -> bool:
        """Whether a component needs a featurizer with finitely many states."""
        return any("discrete_states" in c.needs for c in self.components())


def choose(
    method: str, exploration: str | None, featurizer: Featurizer | str | None = None
) -> Choice:
    """The registered components for ``make_agent(env, method, exploration, featurizer=...)``.

    An agent that stands alone (``rmax``) ignores ``exploration``.
    """
    standalone = registry.standalone_agent(method)
    if standalone is not None:
        approximator = explorer = None
        agent = standalone
    else:
        if method not in registry.names("approximator"):
            raise ConfigError(
                f"unknown approximator {method!r}; choose one of {registry.methods()}"
            )
        approximator = registry.get("approximator", method)
        if exploration is None or exploration not in registry.names("explorer"):
            raise ConfigError(
                f"unknown exploration {exploration!r}; choose one of {registry.names('explorer')}"
            )
        explorer = registry.get("explorer", exploration)
        agent = registry.get("agent", "q_learning")
    feature_component = None
    if not isinstance(featurizer, Featurizer):
        feature_component = registry.get("featurizer", featurizer or "default")
    return Choice(method, agent, approximator, explorer, feature_component)


def options_taken(
    method: str,
    exploration: str | None,
    options: dict[str, Any],
    featurizer: Featurizer | str | None = None,
) -> dict[str, Any]:
    """The entries of ``options`` that ``make_agent(env, method, exploration)`` takes.

    ``preset`` is always kept. This is how one set of shared options (a spec's) reaches several
    kinds of agent.
    """
    accepted = choose(method, exploration, featurizer).accepted() | {"preset"}
    return {k: v for k, v in options.items() if k in accepted}


def resolve_parameters(
    choice: Choice, preset: str, overrides: dict[str, Any], where: str = "make_agent"
) -> dict[str, Any]:
    """Each component's validated parameters, by kind.

    The preset's values for the parameters the components take, overridden by ``overrides``, in
    which every key must be taken by one of the components.
    """
    bundle = preset_values(preset)
    accepted = choice.accepted()
    unknown = sorted(set(overrides) - accepted)
    if unknown:
        close = [m for k in unknown for m in difflib.get_close_matches(k, accepted, n=1)]
        hint = f" (did you mean {', '.join(repr(m) for m in close)}?)" if close else ""
        raise ConfigError(
            f"{where}: unknown hyperparameter(s) {unknown} for {choice.describe()}{hint}; "
            f"it takes {sorted(accepted)}"
        )
    values = {k: v for k, v in presets.for_method(bundle, choice.method).items() if k in accepted}
    return _validated(choice, values | overrides)


def _validated(choice: Choice, values: dict[str, Any]) -> dict[str, Any]:
    params: dict[str, Any] = {}
    for component in choice.components():
        cls = component.params_class()
        if cls is None:
            continue
        own = {k: v for k, v in values.items() if k in component.param_names()}
        params[component.kind] = validate(cls, own, f"{component.kind} {component.name!r}")
    return params


def _flat(params: dict[str, Any]) -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for value in params.values():
        flat |= dataclasses.asdict(value)
    return flat


def all_defaults() -> dict[str, Any]:
    """Every registered parameter with its default (before any preset)."""
    merged: dict[str, Any] = {}
    for kind in ("featurizer", "agent", "approximator", "explorer"):
        for name in registry.names(kind):
            cls = registry.get(kind, name).params_class()
            if cls is not None:
                merged |= defaults(cls)
    return merged


def make_env(env: gym.Env | str) -> gym.Env:
    """``env`` itself, or ``gym.make(env)`` for an id (geql's ids registered first).

    An id Gymnasium cannot make (unknown, deprecated, or its package missing, such as Box2D for
    LunarLander) is one EnvironmentMismatchError with Gymnasium's explanation.
    """
    if isinstance(env, str):
        import geql.envs  # noqa: F401  (registers the geql/ ids)

        try:
            return gym.make(env)
        except (gym.error.Error, ImportError) as error:
            raise EnvironmentMismatchError(f"cannot make environment {env!r}: {error}") from error
    if not isinstance(env, gym.Env):
        raise EnvironmentMismatchError(f"expected a gymnasium.Env or an env id, got {type(env)}")
    return env


def _check_action_space(env: gym.Env) -> int:
    space = env.action_space
    if not isinstance(space, spaces.Discrete):
        raise EnvironmentMismatchError(
            f"geql agents need a Discrete action space; this env has {space}"
        )
    if int(space.start) != 0:
        raise EnvironmentMismatchError(f"the Discrete action space must start at 0, got {space}")
    return int(space.n)


def _build(
    env: gym.Env,
    choice: Choice,
    params: dict[str, Any],
    config: dict[str, Any],
    seed: np.random.SeedSequence,
    featurizer: Featurizer | str | None,
    fit: bool,
    arrays: dict[str, np.ndarray] | None = None,
    collapser: Any = None,
) -> Agent:
    context = BuildContext(
        env=env,
        n_actions=_check_action_space(env),
        seed=seed,
        seed_entropy=config["seed_entropy"],
        config=config,
        fit=fit,
        arrays=arrays,
        tabular=choice.discrete_states,
        extras={"collapser": collapser} if collapser is not None else {},
    )
    if isinstance(featurizer, Featurizer):
        context.featurizer = featurizer
    else:
        context.featurizer = choice.featurizer.build(params.get("featurizer"), context)
    if choice.discrete_states and context.featurizer.n_states is None:
        raise EnvironmentMismatchError(f"{choice.method} needs a featurizer with discrete states")
    context.gamma = params["agent"].gamma
    if choice.approximator is not None:
        context.q_function = choice.approximator.build(params.get("approximator"), context)
    if choice.explorer is not None:
        context.explorer = choice.explorer.build(params.get("explorer"), context)
    return choice.agent.build(params["agent"], context)


def make_agent(
    env: gym.Env | str,
    approximator: str = "booster",
    exploration: str | None = "uniform",
    *,
    seed: int | np.random.SeedSequence | None = None,
    featurizer: Featurizer | str | None = None,
    preset: str = DEFAULT_PRESET,
    visual_system: VisualSystem | None = None,
    **hyperparameters: Any,
) -> Agent:
    """Build an agent for ``env``.

    ``approximator`` is one of booster (GEQL), linear, batchboost, forest, tabular (each Q-learning
    with that approximator), or a standalone agent: rmax, sb3-dqn or sb3-ppo (the last two need
    the ``compare`` extra); ``exploration`` is uniform or iauu (ignored by standalone agents).
    ``featurizer`` is a :class:`~geql.featurizers.Featurizer`, a registered name, or ``None`` for
    the default one of the observation space. ``preset`` names a bundle of hyperparameters in
    :mod:`geql.presets`: ``"geql"`` (geql's measured defaults), ``"paper"`` (Algorithm 1 with the
    paper's constants), ``"geql-long-horizon"`` (for rewards that come a hundred or more steps
    after the decisions, as Acrobot's), ``"geql-long-run"`` (for runs past the defaults' peak of
    about 50 target refreshes: more backups per step, and a greedy policy that holds as they
    accumulate), ``"geql-v1"`` (geql's first defaults, better in short runs),
    ``"geql-v2"`` (the defaults before the L2-penalized leaves), ``"geql-v3"`` (the defaults
    before a round per 35 steps) or ``"geql-v4"`` (the defaults before policy selection);
    ``hyperparameters`` override it, and each must be a parameter of one of the chosen components
    (their dataclasses in :mod:`geql.registry` say which, with ranges).
    ``visual_system`` (a :class:`~geql.visual_system.VisualSystem`) gives the paper's shared
    keypoint featurizer and IAUU's state collapser, fit once per task, instead of fitting them
    for this agent. The same seed gives the same agent and the same learning run, bit for bit.
    """
    seed_seq = check_seed(seed, "make_agent")  # before anything is made or built
    if registry.standalone_agent(approximator) is not None:
        exploration = None  # rmax and the SB3 agents explore their own way
    shared_collapser = None
    if visual_system is not None:
        if featurizer is not None and featurizer != "visual":
            raise ConfigError("pass either a featurizer or a visual_system, not both")
        featurizer, shared_collapser = visual_system.featurizer, visual_system.collapser
    choice = choose(approximator, exploration, featurizer)
    params = resolve_parameters(choice, preset, hyperparameters)
    choice.agent.check_requirements()  # a missing optional package, before any work
    env = make_env(env)
    config = {
        "preset": preset,
        "approximator": approximator,
        "exploration": exploration,
        "seed_entropy": int(seed_seq.generate_state(1, np.uint64)[0]),
    } | _flat(params)
    return _build(env, choice, params, config, seed_seq, featurizer, True, None, shared_collapser)


def restore_agent(
    path: str | os.PathLike[str],
    env: gym.Env | str | None = None,
    featurizer: Featurizer | None = None,
) -> Agent:
    """What :meth:`geql.Agent.load` does: rebuild the saved components, put the arrays back."""
    meta, arrays = read_agent_file(path)
    if not isinstance(meta.get("env"), dict) or not isinstance(meta.get("config"), dict):
        raise CorruptFileError(f"model file {path} has malformed metadata")
    env = recorded_env(meta["env"], path) if env is None else make_env(env)
    try:
        check_same_env(meta["env"], env, path)
        config = dict(meta["config"])
        saved_featurizer: Featurizer | str | None = featurizer
        name = str(arrays.get("featurizer_name", ""))
        if featurizer is None and name in registry.names("featurizer"):
            saved_featurizer = name  # the fixed featurizers are rebuilt from the env's space
        choice = choose(config["approximator"], config["exploration"], saved_featurizer)
        params = _validated(choice, config)
        agent = _build(
            env,
            choice,
            params,
            config,
            np.random.SeedSequence(config["seed_entropy"]),
            saved_featurizer,
            fit=False,
            arrays=arrays,
        )
    except GeqlError:
        raise
    except KeyError as error:
        raise CorruptFileError(f"model file {path} lacks the setting {error}") from error
    except (TypeError, ValueError, IndexError, AttributeError) as error:
        raise CorruptFileError(f"model file {path} has malformed metadata ({error})") from error
    n_features, episodes_done = meta.get("n_features"), meta.get("episodes_done")
    for name, value, least in (("n_features", n_features, 1), ("episodes_done", episodes_done, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or value < least:
            raise CorruptFileError(
                f"model file {path} has malformed metadata ({name} = {value!r}, "
                f"expected an integer >= {least})"
            )
    if agent.featurizer.n_features != n_features:
        raise EnvironmentMismatchError(
            f"model file {path} was trained on {n_features} features, but this env's "
            f"featurizer gives {agent.featurizer.n_features}"
        )
    try:
        agent._load_state_arrays(arrays)
    except (KeyError, ValueError, TypeError, IndexError) as error:
        raise CorruptFileError(
            f"model file {path} is incomplete or inconsistent: {error}"
        ) from error
    agent.episodes_done_ = episodes_done
    return agent


def load(
    path: str | os.PathLike[str],
    env: gym.Env | str | None = None,
    featurizer: Featurizer | None = None,
) -> Agent:
    """Restore an agent written by ``agent.save(path)``, acting in ``env`` (``Agent.load``).

    Without ``env``, in a fresh copy of the env the file records (its Gymnasium spec).
    """
    return Agent.load(path, env, featurizer)


DEFAULTS: dict[str, Any] = all_defaults()
