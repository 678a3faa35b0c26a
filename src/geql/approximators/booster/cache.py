"""The values the booster keeps on its buffered transitions, so a round reads only its new trees.

Every round's targets and residuals read ``Q`` (and the frozen target) at every buffered row.
Recomputing them would read every tree at every row; instead they are computed once when a row
enters the buffer and moved by each new tree alone. Within an episode a row's next state is the
next row's state, so a new tree is read at about one next state per episode apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# The arrays a new episode's rows extend; ``target_next_max`` and ``gaps`` are derived from the
# frozen target and never carried over.
ROWS = ("left", "Q", "Q2", "T2", "follows", "T", "codes")


@dataclass
class BufferCache:
    """Per-row arrays over the buffer, row ``i`` of each for the buffer's transition ``i``.

    ``Q`` and ``Q2`` are the current values at ``X`` and ``X2``; ``T2`` and ``T`` the frozen
    target's (``T`` only with advantage learning under a frozen target); ``left`` how many later
    rows the row's episode has; ``follows`` whether the next row's state is this row's next
    state; ``codes`` the histogram codes of the features a tree splits on (with ``max_bins``).
    ``target_next_max`` and ``gaps`` are taken from the frozen target once and reused until it
    or the buffer changes: :meth:`refreshed` and a new episode (a new cache) drop them.
    """

    left: np.ndarray
    Q: np.ndarray
    Q2: np.ndarray
    T2: np.ndarray
    follows: np.ndarray
    T: np.ndarray | None = None
    codes: np.ndarray | None = None
    target_next_max: np.ndarray | None = None
    gaps: np.ndarray | None = None

    def __post_init__(self) -> None:
        # Rows whose next state is not the next row's state (about one per episode): only their
        # next states are read through each round's new trees (see ``add``).
        self.lone_next = np.flatnonzero(~self.follows)

    def slid(self, previous: BufferCache | None, kept: int) -> BufferCache:
        """The buffer: the last ``kept`` rows of ``previous``, then these (a new episode's)."""
        if previous is None or kept == 0:
            return self
        joined = {}
        for name in ROWS:
            new, old = getattr(self, name), getattr(previous, name)
            joined[name] = None if new is None else np.concatenate([old[len(old) - kept :], new])
        return BufferCache(**joined)

    def add(self, added: np.ndarray, added_next: np.ndarray) -> None:
        """Move ``Q`` by new trees' values ``added`` at ``X``, and ``Q2`` by them at ``X2``.

        ``added_next`` holds the new trees' values at the lone next states only: at a row whose
        next state is the next row's state, ``Q2`` moves by what the next row's ``Q`` moves by
        (the same state through the same trees: the same bits).
        """
        self.Q += added
        added2 = np.empty_like(added)
        added2[:-1] = added[1:]  # what every following row takes (a shift, not a gather)
        added2[self.lone_next] = added_next
        self.Q2 += added2

    def shift(self, delta: np.ndarray, delta_next: np.ndarray) -> None:
        """Move ``Q`` and ``Q2`` by ``delta`` at ``X`` and ``delta_next`` at ``X2`` (every row)."""
        self.Q += delta
        self.Q2 += delta_next

    def refreshed(self, with_T: bool) -> None:
        """The frozen target becomes the current ``Q``; what was derived from it is dropped."""
        self.T2 = self.Q2.copy()
        self.target_next_max = None
        if with_T:
            self.T = self.Q.copy()
            self.gaps = None
