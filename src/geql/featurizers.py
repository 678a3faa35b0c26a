"""Featurizers turn a Gymnasium observation into the float vector an approximator reads.

The default featurizer follows the observation space:

- ``Discrete(n)``: one-hot for function approximators, the state index for tabular learners;
- ``Box`` / ``MultiBinary`` / ``MultiDiscrete``: the values, flattened;
- ``Tuple``: its parts concatenated, where a ``Discrete`` part is its integer value (Blackjack's
  observation becomes the paper's three features: player sum, dealer card, usable ace);
- ``Dict``: its parts concatenated in key order.

A tabular featurizer needs a finite state set: ``Discrete`` or a ``Tuple`` of ``Discrete`` parts,
which it numbers with ``numpy.ravel_multi_index``.

An env family may name a registered featurizer as its default instead (:data:`ENV_DEFAULTS`,
filled by the module that registers the family: MinAtar's games default to ``minatar-coords``,
which GEQL learns from far better than from the flattened frame; docs/guide/environments).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from gymnasium import spaces

from geql import registry
from geql.errors import EnvironmentMismatchError
from geql.registry import BuildContext


class Featurizer:
    """A callable ``obs -> float64 vector`` with its output size ``n_features``.

    ``n_states`` is set for tabular featurizers (the vector then holds one state index).
    """

    def __init__(
        self,
        transform: Callable[[Any], np.ndarray],
        n_features: int,
        n_states: int | None = None,
        name: str = "custom",
    ) -> None:
        self.transform = transform
        self.n_features = int(n_features)
        self.n_states = n_states
        self.name = name

    def __call__(self, obs: Any) -> np.ndarray:
        return self.transform(obs)

    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        """What a learned featurizer must save beside the agent (nothing for fixed ones)."""
        return {}

    def __repr__(self) -> str:
        return f"Featurizer({self.name}, n_features={self.n_features}, n_states={self.n_states})"


def _shown(value: Any, limit: int = 80) -> str:
    """``repr(value)`` on one line, cut at ``limit`` characters (an error message's "got ...")."""
    text = " ".join(repr(value).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def observation_problem(space: spaces.Space, obs: Any) -> str | None:
    """Why ``obs`` cannot be an observation of ``space`` (``"expected ..., got ..."``), or None.

    What the featurizers and the Q-functions need, not all of ``space.contains``: the structure
    (a tuple's length, a dict's keys), each array's shape, a numeric dtype (no strings, objects
    or complex numbers; no floats where the space holds integers), finite values, and for
    ``Discrete`` an integer in range (it is an index: -1 would wrap to the last state, 1.7 be
    cut to 1). A ``Box``'s bounds are not enforced: envs emit values past them (float64 rounding
    at a float32 bound, declared ranges their dynamics overshoot), and the approximators are
    defined on every finite vector. Spaces without a default featurizer (``Text``, ``Graph``)
    are not checked: a custom featurizer decides what it takes.
    """
    if isinstance(space, spaces.Discrete):
        if isinstance(obs, np.ndarray) and obs.ndim == 0:
            obs = obs[()]
        low, high = int(space.start), int(space.start) + int(space.n)
        # bool is an int, as in Gymnasium's Discrete.contains.
        if not isinstance(obs, int | np.integer) or not low <= obs < high:
            return f"expected an integer in [{low}, {high}), got {_shown(obs)}"
        return None
    if isinstance(space, spaces.Tuple):
        parts = space.spaces
        if not isinstance(obs, tuple | list) or len(obs) != len(parts):
            return f"expected a tuple of {len(parts)} parts, got {_shown(obs)}"
        for i, (part, value) in enumerate(zip(parts, obs, strict=True)):
            problem = observation_problem(part, value)
            if problem is not None:
                return f"part {i}: {problem}"
        return None
    if isinstance(space, spaces.Dict):
        keys = list(space.spaces)
        if not isinstance(obs, Mapping) or sorted(obs, key=str) != sorted(keys, key=str):
            return f"expected a dict with the keys {keys}, got {_shown(obs)}"
        for key, part in space.spaces.items():
            problem = observation_problem(part, obs[key])
            if problem is not None:
                return f"{key!r}: {problem}"
        return None
    if isinstance(space, spaces.Box | spaces.MultiBinary | spaces.MultiDiscrete):
        try:
            array = np.asarray(obs)
        except ValueError:  # a ragged list
            return f"expected an array of shape {space.shape}, got {_shown(obs)}"
        kinds = "biuf" if space.dtype is not None and space.dtype.kind == "f" else "biu"
        if array.dtype.kind not in kinds:
            number = "numbers" if "f" in kinds else "integers"
            return f"expected {number}, got {_shown(obs)} (dtype {array.dtype})"
        if array.shape != space.shape:
            return f"expected shape {space.shape}, got shape {array.shape}"
        if array.dtype.kind == "f" and not np.isfinite(array).all():
            return f"expected finite values, got {_shown(obs)}"
        return None
    return None


def check_observation(space: spaces.Space, obs: Any, where: str) -> None:
    """An EnvironmentMismatchError naming ``space`` and ``obs`` if ``obs`` does not fit it."""
    problem = observation_problem(space, obs)
    if problem is not None:
        raise EnvironmentMismatchError(
            f"{where}: the observation does not fit the env's observation space "
            f"{_shown(space, 200)}: {problem}"
        )


def _flat_size(space: spaces.Space) -> int:
    if isinstance(space, spaces.Discrete):
        return 1
    if isinstance(space, spaces.Tuple):
        return sum(_flat_size(s) for s in space.spaces)
    if isinstance(space, spaces.Dict):
        return sum(_flat_size(s) for s in space.spaces.values())
    if isinstance(space, spaces.Box | spaces.MultiBinary | spaces.MultiDiscrete):
        return int(np.prod(space.shape))
    raise EnvironmentMismatchError(f"observation space {space} has no default featurizer")


def _flat_values(space: spaces.Space, obs: Any) -> np.ndarray:
    if isinstance(space, spaces.Discrete):
        return np.array([float(obs)])
    if isinstance(space, spaces.Tuple):
        return np.concatenate([_flat_values(s, o) for s, o in zip(space.spaces, obs, strict=True)])
    if isinstance(space, spaces.Dict):
        return np.concatenate([_flat_values(s, obs[k]) for k, s in space.spaces.items()])
    return np.asarray(obs, dtype=np.float64).ravel()


def default_featurizer(observation_space: spaces.Space, tabular: bool = False) -> Featurizer:
    """The featurizer for an observation space (see the module docstring)."""
    space = observation_space
    if tabular:
        if isinstance(space, spaces.Discrete):
            start = int(space.start)
            return Featurizer(
                lambda obs: np.array([float(int(obs) - start)]), 1, int(space.n), "index"
            )
        if isinstance(space, spaces.Tuple) and all(
            isinstance(s, spaces.Discrete) for s in space.spaces
        ):
            dims = tuple(int(s.n) for s in space.spaces)
            starts = np.array([int(s.start) for s in space.spaces])

            def tuple_index(obs: Any) -> np.ndarray:
                idx = np.ravel_multi_index(tuple(np.asarray(obs) - starts), dims)
                return np.array([float(idx)])

            return Featurizer(tuple_index, 1, int(np.prod(dims)), "tuple-index")
        raise EnvironmentMismatchError(
            f"a tabular learner needs a Discrete observation space or a Tuple of Discrete spaces, "
            f"got {space}"
        )
    if isinstance(space, spaces.Discrete):
        n, start = int(space.n), int(space.start)
        eye = np.eye(n)
        return Featurizer(lambda obs: eye[int(obs) - start], n, None, "one-hot")
    if isinstance(space, spaces.Tuple) and all(
        isinstance(s, spaces.Discrete) for s in space.spaces
    ):
        # The hot path for Blackjack: the tuple's integers are the features.
        return Featurizer(
            lambda obs: np.array(obs, dtype=np.float64), len(space.spaces), None, "tuple"
        )
    size = _flat_size(space)
    if isinstance(space, spaces.Box | spaces.MultiBinary | spaces.MultiDiscrete):
        # The hot path for CartPole and Acrobot: one array, no dispatch on the space per step.
        return Featurizer(
            lambda obs: np.asarray(obs, dtype=np.float64).ravel(), size, None, "flatten"
        )
    return Featurizer(lambda obs: _flat_values(space, obs), size, None, "flatten")


def resolve_featurizer(
    featurizer: Featurizer | str | None, observation_space: spaces.Space, tabular: bool
) -> Featurizer:
    """A ``Featurizer`` from an instance, ``"default"``, or ``None`` (the default one)."""
    if isinstance(featurizer, Featurizer):
        return featurizer
    if featurizer is None or featurizer == "default":
        return default_featurizer(observation_space, tabular=tabular)
    if featurizer in registry.names("featurizer"):
        raise EnvironmentMismatchError(
            f"featurizer {featurizer!r} is fit on an env: pass it to geql.make_agent"
        )
    raise EnvironmentMismatchError(
        f"unknown featurizer {featurizer!r}; pass a Featurizer or one of "
        f"{list(registry.names('featurizer'))}"
    )


# Env id -> the registered featurizer the ``default`` one is for that env (function
# approximators only; a tabular learner keeps the space's numbering). Filled by the modules that
# register env families, so this module names none of them.
ENV_DEFAULTS: dict[str, str] = {}


def build_default_featurizer(params: None, context: BuildContext) -> Featurizer:
    """The registry's builder of the ``default`` featurizer: the env's own, else the space's."""
    spec = getattr(context.env, "spec", None)
    own = None if context.tabular or spec is None else ENV_DEFAULTS.get(spec.id)
    if own is not None:
        return registry.get("featurizer", own).build(None, context)
    return default_featurizer(context.env.observation_space, tabular=context.tabular)
