"""What the booster's trees are fit to: TD targets, and the frozen target's schedule.

A frozen target is a copy of ``Q`` that the targets read between refreshes: the ensemble's first
``k`` trees, so freezing copies nothing. Each refresh is one Bellman backup; with a fixed target
the booster does approximate value iteration instead of chasing a target that moves with every
tree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geql.approximators.booster.cache import BufferCache
from geql.approximators.booster.params import BoosterParams
from geql.transitions import Transitions, row_argmax, row_max


@dataclass
class TargetSchedule:
    """When the frozen target is refreshed, and which trees it reads.

    ``rounds`` counts every boosting round; ``refreshed_at`` is the round of the last refresh;
    ``trees`` is how many of the ensemble's first trees the target reads; ``refreshes`` counts
    the refreshes (the Bellman backups: from Q = 0, after ``k`` of them the values see at most
    ``k + 1`` steps ahead).
    """

    every: int
    warmup: int = 0
    rounds: int = 0
    refreshed_at: int = 0
    trees: int = 0
    refreshes: int = 0

    def period(self) -> int:
        """Rounds between refreshes now: ``every``, after growing from 1 over ``warmup`` rounds.

        Early on, when the values are far from any fixed point, a short period lets them travel
        fast; later the full period keeps the fit stable.
        """
        if not self.warmup or self.rounds >= self.warmup:
            return self.every
        return max(1, -(-self.every * self.rounds // self.warmup))

    def end_round(self) -> bool:
        """Count a round; whether the target is due for a refresh."""
        self.rounds += 1
        return bool(self.every) and self.rounds - self.refreshed_at >= self.period()

    def refreshed(self, n_trees: int) -> None:
        """The target now reads the ensemble's ``n_trees`` first trees (all there are)."""
        self.trees = n_trees
        self.refreshes += 1
        self.refreshed_at = self.rounds


def follows(batch: Transitions) -> np.ndarray:
    """Whether each row's next state is the next row's state: within an episode, all but the last.

    Compared exactly, as the trees compare (``-0.0`` and ``0.0`` go the same way).
    """
    out = np.zeros(len(batch), dtype=np.bool_)
    out[:-1] = (batch.X2[:-1] == batch.X[1:]).all(axis=1)
    return out


def n_step_targets(
    data: Transitions,
    left: np.ndarray,
    greedy_next: np.ndarray,
    next_value: np.ndarray,
    gamma: float,
    n: int,
) -> np.ndarray:
    """n-step Q-learning targets, cut at the first action that is not greedy (Watkins).

    Row ``i``'s target is ``r_i + gamma r_{i+1} + ... + gamma^k max_a' Q(x2_{i+k}, a')``: it
    follows the episode for up to ``n`` steps while each later action ``a_{i+j}`` is the greedy
    one (``greedy_next[i+j-1]``, the argmax of Q at ``x2_{i+j-1}``), so exploratory steps never
    leak into another action's value; a terminal step ends it with no bootstrap. ``left[i]`` is
    how many later rows the episode of row ``i`` has in ``data``. ``n = 1`` is Eq. 2's target.
    """
    targets = data.R.copy()
    size = len(data)
    rows = np.arange(size)
    last = rows.copy()
    following = np.zeros(size, dtype=np.bool_)
    following[:-1] = left[:-1] > 0
    following[:-1] &= data.A[1:] == greedy_next[:-1]
    alive = np.ones(size, dtype=np.bool_)
    for k in range(1, n):
        ahead = np.minimum(rows + k, size - 1)
        alive &= (left >= k) & following[np.minimum(rows + k - 1, size - 1)]
        targets += np.where(alive, gamma**k * data.R[ahead], 0.0)
        last = np.where(alive, ahead, last)
    bootstrap = np.where(data.terminated[last], 0.0, next_value[last])
    return targets + gamma ** (last - rows + 1.0) * bootstrap


def next_values(cache: BufferCache, params: BoosterParams) -> np.ndarray:
    """``max_a' Q(x2, a')`` as the targets read it: current, frozen target, or Double-Q."""
    if not params.frozen_target:
        return row_max(cache.Q2)
    if not params.double_q:
        # Fixed between refreshes and new episodes: taken once, not at every round.
        if cache.target_next_max is None:
            cache.target_next_max = row_max(cache.T2)
        return cache.target_next_max
    chosen = row_argmax(cache.Q2)
    return cache.T2[np.arange(len(chosen)), chosen]


def action_gaps(cache: BufferCache, params: BoosterParams, A: np.ndarray) -> np.ndarray:
    """``max_b T(s, b) - T(s, a)`` at every row: how far its action is below the greedy one.

    ``T`` is the frozen target, fixed between refreshes and new episodes (taken once, as the next
    values), or the current ``Q`` without one.
    """
    frozen = params.frozen_target
    if frozen and cache.gaps is not None:
        return cache.gaps
    T = cache.T if frozen else cache.Q
    gaps = row_max(T) - T[np.arange(len(T)), A]
    if frozen:
        cache.gaps = gaps
    return gaps


def td_targets(
    data: Transitions, cache: BufferCache, params: BoosterParams, gamma: float
) -> np.ndarray:
    """Every buffered row's target: Eq. 2's (or n-step), with advantage learning if set.

    Advantage learning (Bellemare et al. 2016) lowers every target by ``beta`` times its
    action's gap to the greedy one, so the greedy values keep their fixed point and every other
    action's gap is stretched ``1 / (1 - beta)`` times: a greedy choice survives approximation
    errors that many times the true gap. Persistent advantage learning never lowers a target
    below ``r + gamma T(s', a)``, what repeating the action at the next state is worth.
    """
    if params.n_step == 1:
        bootstrap = np.where(data.terminated, 0.0, next_values(cache, params))
        targets = data.R + gamma * bootstrap
    else:
        greedy_next = row_argmax(cache.Q2)
        targets = n_step_targets(
            data, cache.left, greedy_next, next_values(cache, params), gamma, params.n_step
        )
    if not params.advantage_learning:
        return targets
    lowered = targets - params.advantage_learning * action_gaps(cache, params, data.A)
    if params.persistent_advantage:  # n_step 1: targets are r + gamma max_a' T(s', a')
        rows = np.arange(len(data))
        kept = (cache.T2 if params.frozen_target else cache.Q2)[rows, data.A]
        stay = data.R + gamma * np.where(data.terminated, 0.0, kept)
        lowered = np.maximum(lowered, stay)
    return lowered
