"""Assembling an agent from registered components: choose them, resolve their parameters, build.

What :func:`geql.make_agent` and :meth:`geql.Agent.load` both need. Every component (agent,
approximator, explorer, featurizer) is reached through its :mod:`geql.registry` entry point, so
this module imports nothing from :mod:`geql.agents`: ``agents/base.py`` (``Agent.load``) and
``api.py`` (``make_agent``) both import it, and neither imports the other's layer upwards.
"""

from __future__ import annotations

import dataclasses
import difflib
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

import geql.envs  # noqa: F401  (registers the geql/ environment ids with Gymnasium)
from geql import presets, registry
from geql.config import defaults, validate
from geql.envs import register_on_demand
from geql.errors import ConfigError, EnvironmentMismatchError
from geql.featurizers import Featurizer
from geql.registry import BuildContext, Component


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
    bundle = presets.preset(preset)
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
    return validated_parameters(choice, values | overrides)


def validated_parameters(choice: Choice, values: dict[str, Any]) -> dict[str, Any]:
    """Each component's parameter dataclass from ``values``, by kind (a saved config's, say).

    Each component takes the entries it declares; a missing one gets its default.
    """
    params: dict[str, Any] = {}
    for component in choice.components():
        cls = component.params_class()
        if cls is None:
            continue
        own = {k: v for k, v in values.items() if k in component.param_names()}
        params[component.kind] = validate(cls, own, f"{component.kind} {component.name!r}")
    return params


def flat_parameters(params: dict[str, Any]) -> dict[str, Any]:
    """Every component's parameters in one dict (what an agent's ``config`` records)."""
    flat: dict[str, Any] = {}
    for value in params.values():
        flat |= dataclasses.asdict(value)
    return flat


def all_defaults() -> dict[str, Any]:
    """Every registered parameter with its default (before any preset).

    It imports every registered component's module, to read its parameter dataclass.
    """
    merged: dict[str, Any] = {}
    for kind in ("featurizer", "agent", "approximator", "explorer"):
        for name in registry.names(kind):
            cls = registry.get(kind, name).params_class()
            if cls is not None:
                merged |= defaults(cls)
    return merged


def make_env(env: gym.Env | str) -> gym.Env:
    """``env`` itself, or ``gym.make(env)`` for an id (geql's ids are registered).

    An id Gymnasium cannot make (unknown, deprecated, or its package missing, such as Box2D for
    LunarLander) is one EnvironmentMismatchError with Gymnasium's explanation.
    """
    if isinstance(env, str):
        register_on_demand(env)
        try:
            return gym.make(env)
        except (gym.error.Error, ImportError) as error:
            raise EnvironmentMismatchError(f"cannot make environment {env!r}: {error}") from error
    if not isinstance(env, gym.Env):
        raise EnvironmentMismatchError(f"expected a gymnasium.Env or an env id, got {type(env)}")
    return env


def check_action_space(env: gym.Env) -> int:
    """The number of actions of ``env``; an EnvironmentMismatchError unless it is ``Discrete(n)``.

    geql's agents choose among the actions ``0 .. n - 1``.
    """
    space = env.action_space
    if not isinstance(space, spaces.Discrete):
        raise EnvironmentMismatchError(
            f"geql agents need a Discrete action space; this env has {space}"
        )
    if int(space.start) != 0:
        raise EnvironmentMismatchError(f"the Discrete action space must start at 0, got {space}")
    return int(space.n)


def build_agent(
    env: gym.Env,
    choice: Choice,
    params: dict[str, Any],
    config: dict[str, Any],
    seed: np.random.SeedSequence,
    featurizer: Featurizer | str | None,
    fit: bool,
    arrays: dict[str, np.ndarray] | None = None,
    collapser: Any = None,
) -> Any:
    """Build ``choice``'s components for ``env``, featurizer first, the agent last.

    Returns the agent (a :class:`geql.Agent`): its class comes from the registry, so this
    module, below the agents, does not name it.

    ``fit`` is False when a saved agent is restored: learned state then comes from ``arrays``
    (the components read what they need at build time; the agent's own arrays are put back by
    ``Agent.load``). ``collapser`` is a shared state collapser for IAUU (a visual system's).
    """
    context = BuildContext(
        env=env,
        n_actions=check_action_space(env),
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
    if choice.approximator is not None:
        context.gamma = params["agent"].gamma  # the approximator's TD targets discount by it
        context.q_function = choice.approximator.build(params.get("approximator"), context)
    if choice.explorer is not None:
        context.explorer = choice.explorer.build(params.get("explorer"), context)
    return choice.agent.build(params.get("agent"), context)  # None: it takes no parameters
