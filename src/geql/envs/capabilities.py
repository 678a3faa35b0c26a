"""What an environment can declare it offers, instead of generic code probing for it.

- An exact model: an env whose dynamics are known subclasses :class:`KnownModel` (RMax reads its
  largest expected reward from it; tests compare learned values with it).
- Values worth keeping per episode: an env lists the numeric ``info`` keys of its final step
  that the learning record should keep as columns in ``metadata["episode_info"]`` (Gymnasium's
  place for what an env class declares about itself); the column is ``final_<key>``.
- Values worth keeping per step: ``metadata["step_info"]`` lists numeric ``info`` keys recorded
  at every step (the column ``step_<key>`` holds one array per episode); a spec may choose
  others with its ``step_info`` field.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

EPISODE_INFO = "episode_info"
STEP_INFO = "step_info"


class KnownModel(ABC):
    """A mixin for envs with finitely many states whose exact dynamics they can give."""

    @abstractmethod
    def transition_model(self) -> tuple[np.ndarray, np.ndarray]:
        """``P[s, a, s']`` transition probabilities and ``R[s, a]`` expected rewards."""


def episode_info_keys(env: Any) -> tuple[str, ...]:
    """The final-step ``info`` keys ``env`` (or the env it wraps) declares worth keeping."""
    unwrapped = getattr(env, "unwrapped", env)
    return tuple(getattr(unwrapped, "metadata", {}).get(EPISODE_INFO, ()))


def step_info_keys(env: Any) -> tuple[str, ...]:
    """The per-step ``info`` keys ``env`` (or the env it wraps) declares worth keeping."""
    unwrapped = getattr(env, "unwrapped", env)
    return tuple(getattr(unwrapped, "metadata", {}).get(STEP_INFO, ()))
