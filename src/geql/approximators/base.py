"""The interface every Q-function approximator follows, and what they share."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections import deque
from typing import Any

import numpy as np

from geql.errors import ConfigError
from geql.registry import BuildContext
from geql.transitions import Transitions


class QFunction(ABC):
    """A Q-function over feature vectors, updated once per episode (Algorithm 1, lines 8-9).

    ``values`` maps ``(n, d)`` features to ``(n, n_actions)`` values; ``values_row`` is the
    single-row fast path the agent calls every step. ``observe_step`` (called after every
    transition; the Q table learns there) and ``plan`` (told how many episodes a run will have;
    the batch learners size their ensembles by it) are hooks with no-op defaults. Subclasses set
    ``Params`` (their parameter dataclass) and ``from_params`` (the registry's builder).
    """

    n_actions: int
    n_features: int
    Params: type

    @classmethod
    @abstractmethod
    def from_params(cls, params: Any, context: BuildContext) -> QFunction:
        """Build the approximator from validated parameters for ``context``'s agent."""

    @abstractmethod
    def values(self, X: np.ndarray) -> np.ndarray:
        """``Q(x, a)`` for every row of ``X`` and every action: ``(n, n_actions)``."""

    @abstractmethod
    def values_row(self, x: np.ndarray) -> np.ndarray:
        """``Q(x, .)`` for one feature vector."""

    @abstractmethod
    def update(self, batch: Transitions, t: int) -> None:
        """Learn from episode ``t``'s transitions."""

    def observe_step(  # noqa: B027 - a hook, a no-op unless overridden
        self, x: np.ndarray, action: int, reward: float, x2: np.ndarray, terminated: bool, t: int
    ) -> None:
        """Hook called after every transition (no-op unless the approximator learns online)."""

    def plan(self, episodes: int) -> None:  # noqa: B027 - a hook, a no-op unless overridden
        """Hook: the run will have ``episodes`` episodes in total (no-op by default)."""

    def scalars(self, t: int) -> dict[str, float]:
        """What to log about the model after episode ``t`` (step size, size; none by default)."""
        return {}

    # -- snapshots: acting later with the model as it was (policy selection) ------------------
    def snapshot(self) -> int | None:
        """A token for the model as it is now, to act with later; None if none are kept.

        The Q-learning loop takes one before every episode, so that it can keep the policy that
        played its best training episodes (``geql.agents.selection``). An approximator that
        keeps no snapshots (the default) is always acted with as it is.
        """
        return None

    def snapshot_valid(self, token: int) -> bool:
        """Whether the model ``token`` names can still be acted with."""
        return False

    def values_row_at(self, x: np.ndarray, token: int) -> np.ndarray:
        """``Q(x, .)`` under the model as it was when ``snapshot`` returned ``token``."""
        raise NotImplementedError(f"{type(self).__name__} keeps no snapshots")

    @abstractmethod
    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        """What was learned, as named arrays (saved without pickle)."""

    @abstractmethod
    def load_arrays(self, arrays: dict[str, np.ndarray], prefix: str = "") -> None:
        """Restore what :meth:`to_arrays` wrote."""


def check_sizes(n_actions: int, n_features: int, gamma: float) -> None:
    """Validate the arguments every approximator takes."""
    if n_actions < 1:
        raise ConfigError(f"n_actions must be >= 1, got {n_actions}")
    if n_features < 1:
        raise ConfigError(f"n_features must be >= 1, got {n_features}")
    if not 0.0 <= gamma < 1.0:
        raise ConfigError(f"gamma must be in [0, 1), got {gamma}")


def as_matrix(X: np.ndarray, n_features: int) -> np.ndarray:
    """``X`` as a C-contiguous float64 ``(n, n_features)`` matrix, or a clear error."""
    X = np.ascontiguousarray(X, dtype=np.float64)
    if X.ndim == 1:
        X = X.reshape(1, -1)
    if X.ndim != 2 or X.shape[1] != n_features:
        raise ValueError(f"expected features of shape (n, {n_features}), got {X.shape}")
    return X


def saved_array(
    arrays: dict[str, np.ndarray], key: str, expected_shape: tuple[int, ...], what: str
) -> np.ndarray:
    """A float64 copy of ``arrays[key]``, or a ConfigError if its shape is not the expected one."""
    value = np.array(arrays[key], dtype=np.float64)
    if value.shape != expected_shape:
        raise ConfigError(f"saved {what} has shape {value.shape}, expected {expected_shape}")
    if not np.isfinite(value).all():
        raise ConfigError(f"saved {what} holds NaN or infinite values")
    return value


FIELDS = ("X", "A", "R", "X2", "terminated")


class EpisodeWindow:
    """The most recent episodes a per-episode learner fits on together.

    It keeps the shortest run of latest episodes that holds at least ``size`` episodes and at
    least ``min_transitions`` transitions (``min_transitions=0``: exactly the last ``size``).

    The window's transitions live in one contiguous store per field, oldest first: an episode
    is written once after the newest, the oldest leave by moving the start, and the store is
    copied only when it is full (into one twice the size of what it keeps), so an episode costs
    O(its length) amortized however many episodes the window holds (a run of one-step Blackjack
    hands holds thousands). ``add`` returns views of the store; rows a view shows are never
    written again (later episodes go after them, a copy goes to a new store), so a returned
    batch keeps its values.
    """

    def __init__(self, size: int, min_transitions: int = 0) -> None:
        if size < 1:
            raise ConfigError(f"window must be >= 1 episode, got {size}")
        if min_transitions < 0:
            raise ConfigError(f"min_transitions must be >= 0, got {min_transitions}")
        self.size = int(size)
        self.min_transitions = int(min_transitions)
        self._lengths: deque[int] = deque()
        self._count = 0
        self._store: dict[str, np.ndarray] | None = None
        self._start = self._end = 0  # the window's rows in the store

    def add(self, batch: Transitions) -> Transitions:
        """Remember ``batch``; return the transitions of the window's episodes, oldest first."""
        if self.size == 1 and self.min_transitions == 0:
            return batch  # the window is always the latest episode alone (Algorithm 1's)
        self._lengths.append(len(batch))
        self._count += len(batch)
        while len(self._lengths) > self.size and (
            self._count - self._lengths[0] >= self.min_transitions
        ):
            dropped = self._lengths.popleft()
            self._count -= dropped
            self._start += dropped
        self._write(batch)
        if len(self._lengths) == 1:
            return batch
        window = slice(self._start, self._end)
        store = self._store
        assert store is not None
        return Transitions(**{name: store[name][window] for name in FIELDS})

    def _write(self, batch: Transitions) -> None:
        """Append ``batch`` after the newest row (in a larger store when it does not fit).

        A field whose values the store's type cannot hold exactly (float64 features after
        float32 ones) moves the window to a store of the type both promote to, as concatenating
        them would.
        """
        n = len(batch)
        store = self._store
        promoted = store is not None and any(
            np.result_type(store[name], getattr(batch, name)) != store[name].dtype
            for name in FIELDS
        )
        if store is None or promoted or self._end + n > len(store["A"]):
            kept = self._end - self._start
            capacity = max(2 * (kept + n), 64)
            fresh = {}
            for name in FIELDS:
                value = getattr(batch, name)
                dtype = value.dtype if store is None else np.result_type(store[name], value)
                fresh[name] = np.empty((capacity, *value.shape[1:]), dtype=dtype)
                if store is not None:
                    fresh[name][:kept] = store[name][self._start : self._end]
            self._store, self._start, self._end = fresh, 0, kept
            store = fresh
        for name in FIELDS:
            store[name][self._end : self._end + n] = getattr(batch, name)
        self._end += n
