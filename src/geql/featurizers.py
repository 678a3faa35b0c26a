"""Featurizers turn a Gymnasium observation into the float vector an approximator reads.

The default featurizer follows the observation space:

- ``Discrete(n)``: one-hot for function approximators, the state index for tabular learners;
- ``Box`` / ``MultiBinary`` / ``MultiDiscrete``: the values, flattened;
- ``Tuple``: its parts concatenated, where a ``Discrete`` part is its integer value (Blackjack's
  observation becomes the paper's three features: player sum, dealer card, usable ace);
- ``Dict``: its parts concatenated in key order.

A tabular featurizer needs a finite state set: ``Discrete`` or a ``Tuple`` of ``Discrete`` parts,
which it numbers with ``numpy.ravel_multi_index``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces

from geql.errors import EnvironmentMismatchError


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
    return Featurizer(lambda obs: _flat_values(space, obs), size, None, "flatten")


# Featurizers that specs and the CLI can name. "default" follows the observation space; "visual"
# is the paper's keypoint pipeline (geql.vision), fit on the env by make_agent.
FEATURIZER_NAMES = ("default", "visual")


def resolve_featurizer(
    featurizer: Featurizer | str | None, observation_space: spaces.Space, tabular: bool
) -> Featurizer:
    """A ``Featurizer`` from an instance, a registered name, or ``None`` (the default one)."""
    if isinstance(featurizer, Featurizer):
        return featurizer
    if featurizer is None or featurizer == "default":
        return default_featurizer(observation_space, tabular=tabular)
    if featurizer == "visual":
        raise EnvironmentMismatchError(
            "the 'visual' featurizer is fit on an env: pass it to geql.make_agent"
        )
    raise EnvironmentMismatchError(
        f"unknown featurizer {featurizer!r}; pass a Featurizer or one of {FEATURIZER_NAMES}"
    )
