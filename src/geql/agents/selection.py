"""Policy selection by training returns: which of the policies a run played the agent keeps.

A value-based learner's greedy policy need not improve monotonically: on CartPole-v1 the
booster's peaks after about 50 frozen-target refreshes and then falls (README, *Why CartPole
loses to more backups*). Every training episode of the Q-learning loop is played by one fixed
model (Q changes only between episodes), so the training returns already measure the policies
the run went through, at no extra env step. This module chooses among them.

The rule (``select_episode``): a *window* is a run of consecutive training episodes, the
shortest one ending at a given episode that holds at least ``window_steps`` env steps (and at
least two episodes). The best window is the one with the highest mean return (the latest on a
tie); the last window is the one ending at the run's last episode. The agent keeps the policy
that played the best window's last episode only when that window's mean is ahead of the last
window's by more than ``z`` standard errors (Welch's, from the two windows' sample variances);
otherwise, and whenever the best window is the last one, it keeps the final model. When that
episode's own return is nearer the last window's mean than the best window's (the fall began
inside the best window: a window of 2,000 steps holds a hundred of MiniGrid's 7-step episodes),
it keeps the latest policy of the best window whose episode reached the window's mean instead.
A run whose returns still rise (Acrobot) or are too noisy to rank (Blackjack's hands) keeps its
final model; one whose policy has fallen far (CartPole trained past its peak) goes back to the
peak.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SelectedPolicy:
    """The policy a run keeps instead of its final model, and the evidence for it."""

    episode: int  # the training episode (0-based, over the agent's life) that policy played
    first: int  # the best window's first episode
    mean: float  # the best window's mean training return
    last_first: int  # the last window's first episode
    last_mean: float  # the last window's mean training return
    z: float  # how many standard errors the best window is ahead of the last


def _windows(lengths: np.ndarray, window_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """``(starts, ends)``: for every end ``e``, the shortest window ``[s, e)`` of enough steps.

    Only the ends that have such a window of at least two episodes are returned.
    """
    steps = np.concatenate([[0], np.cumsum(lengths, dtype=np.int64)])
    ends = np.arange(2, len(lengths) + 1)
    # The largest s with steps[e] - steps[s] >= window_steps, and at most e - 2.
    starts = np.searchsorted(steps, steps[ends] - window_steps, side="right") - 1
    starts = np.minimum(starts, ends - 2)
    keep = (starts >= 0) & (steps[ends] - steps[np.maximum(starts, 0)] >= window_steps)
    return starts[keep], ends[keep]


def select_episode(
    returns: np.ndarray,
    lengths: np.ndarray,
    eligible: np.ndarray,
    window_steps: int,
    z: float,
) -> SelectedPolicy | None:
    """The training episode whose policy to keep, or None to keep the final model.

    ``eligible[e]``: episode ``e`` was played by one model that can still be acted with (a
    model changed mid-episode, or one the approximator can no longer reconstruct, is not).
    ``window_steps`` of 0 disables selection.
    """
    returns = np.asarray(returns, dtype=np.float64)
    lengths = np.asarray(lengths, dtype=np.int64)
    eligible = np.asarray(eligible, dtype=bool)
    if not len(returns) == len(lengths) == len(eligible):
        raise ValueError("returns, lengths and eligible must have one entry per episode")
    if window_steps <= 0 or len(returns) < 2:
        return None
    starts, ends = _windows(lengths, window_steps)
    if len(ends) == 0 or ends[-1] != len(returns):
        return None
    total = np.concatenate([[0.0], np.cumsum(returns)])
    # Centred on the run's mean, so the sums of squares keep their precision.
    centred = returns - returns.mean()
    sums = np.concatenate([[0.0], np.cumsum(centred)])
    squares = np.concatenate([[0.0], np.cumsum(centred**2)])
    counts = ends - starts
    means = (total[ends] - total[starts]) / counts
    centred_means = (sums[ends] - sums[starts]) / counts
    variances = np.maximum(
        (squares[ends] - squares[starts] - counts * centred_means**2) / (counts - 1), 0.0
    )
    candidates = np.flatnonzero(eligible[ends - 1])
    if len(candidates) == 0:
        return None
    # The highest mean, the latest on a tie.
    best = candidates[np.flatnonzero(means[candidates] == means[candidates].max())[-1]]
    last = len(ends) - 1
    if ends[best] == ends[last]:
        return None
    gap = means[best] - means[last]
    se = float(np.sqrt(variances[best] / counts[best] + variances[last] / counts[last]))
    if not gap > z * se:
        return None
    episode = int(ends[best] - 1)
    if returns[episode] < (means[best] + means[last]) / 2:
        # That episode's own return is nearer the final window's level than the best one's: the
        # fall began inside the best window (many short episodes to a window, MiniGrid's). Keep
        # the latest policy of the window whose own episode reached the window's mean.
        window = np.arange(starts[best], ends[best])
        backed = window[eligible[window] & (returns[window] >= means[best])]
        if len(backed) == 0:
            return None
        episode = int(backed[-1])
    return SelectedPolicy(
        episode=episode,
        first=int(starts[best]),
        mean=float(means[best]),
        last_first=int(starts[last]),
        last_mean=float(means[last]),
        z=float(gap / se) if se > 0 else float("inf"),
    )
