"""``booster``: GEQL's incremental gradient-boosted Q-function (paper section 3.2, Eq. 2).

Algorithm 1 as written: after every episode one small regression tree ``h`` is fit to that
episode's TD residuals ``y_i - Q(s_i, a_i)`` with ``y_i = r_i + gamma * max_a' Q(s_{i+1}, a')``
and added as ``Q <- Q + alpha_t h``; the episode's data is then discarded. That is this class
with its defaults (``window=1``, ``min_transitions=0``, ``steps_per_tree=0``, ``target_every=0``,
``double_q=False``), which is what the ``paper`` preset builds.

geql's own preset changes what each tree sees and how many trees an episode adds, each choice
measured in ``benchmarks/ablation_defaults.py``:

- ``min_transitions``: each tree is fit on the shortest run of latest episodes holding at least
  this many transitions (and at least ``window`` episodes), their residuals recomputed under the
  current ``Q``. A one-step Blackjack hand alone makes every tree a constant.
- ``batch_size``: each tree sees a random subsample of that many of those transitions
  (stochastic gradient boosting), which bounds the cost of a fit whatever the buffer holds.
- ``steps_per_tree``: an episode of ``n`` steps adds ``ceil(n / steps_per_tree)`` boosting rounds
  instead of one, so a 500-step CartPole episode teaches more than a one-step Blackjack hand.
- ``target_every``: targets read a frozen copy of ``Q`` (the ensemble's first ``k`` trees, so
  freezing costs nothing), refreshed every ``target_every`` rounds; ``double_q`` picks the next
  action with the current ``Q`` and values it with the frozen one.
- ``target_warmup``: the target's period grows linearly from 1 round to ``target_every`` over
  the first ``target_warmup`` rounds: early on, when values are far from any fixed point, each
  round bootstraps from the latest ``Q`` and values travel fast; later, the frozen target keeps
  the fit stable. Short runs (a visual task's 200 rounds) thus freeze less than long ones.
- ``target_tolerance``: the target is also refreshed as soon as the mean squared residual has
  shrunk to this fraction of its size at the first round after the last refresh: a target that
  is fit quickly (a small, discrete state space) is replaced quickly, one that is not keeps its
  full period.
- ``balance_rounds``: while the buffer holds fewer than ``min_transitions`` rows, each round fits
  fewer rows, so an episode gets proportionally more rounds (at most one per step): every step
  buys the same fitting work as once the buffer is full, and a short run holds many rounds.
- ``target_per_episode``: the target is refreshed at the start of every update, so an episode's
  rounds all fit the same targets (a step of fitted Q-iteration per episode) and a one-round
  update is plain Q-learning: a frozen target whose period follows the episode's length.
- ``n_step``: n-step Q-learning targets, cut at the first later action that was not the greedy
  one under the current ``Q`` (Watkins), so exploration never leaks into the values; with
  ``n_step_cut="none"`` never cut (uncorrected n-step returns, as Rainbow's and Ape-X's): the
  behaviour's later actions are taken as they were, which propagates values ``n`` times as far
  per backup on a task where exploring costs little (Acrobot) and biases the values where one
  exploratory action can lose the episode (Blackjack).
- ``huber_quantile``: fit each tree to the Huber loss's negative gradient, the residuals clipped
  at this quantile of their sizes (0: plain least squares, as the paper).
- ``l2_regularization``: an L2 penalty ``lambda`` on each tree's leaf values, in samples: a leaf
  is ``sum / (count + lambda)`` instead of the mean, so a leaf fit on a few noisy residuals is
  shrunk towards 0 while one on thousands barely moves, and a split is chosen by the penalized
  gain (``TreeEnsemble.fit_tree``). Invariant to the reward scale, as the rest of the update.
- ``advantage_learning``: Baird's advantage learning operator (Bellemare et al. 2016, "Increasing
  the action gap"): every target loses ``beta * (max_b T(s, b) - T(s, a))``, where ``T`` is the
  frozen target (or ``Q`` without one) at the row's own state. The greedy values keep their fixed
  point and every other action's gap to it is stretched ``1 / (1 - beta)`` times, so a greedy
  choice survives approximation errors of that many times the true gap. With
  ``persistent_advantage`` (persistent advantage learning, the same paper) a target is never
  below ``r + gamma T(s', a)``, what repeating the row's action at the next state is worth: the
  penalty applies only where the action would be worth changing, and a non-greedy action's value
  does not sink below what keeping it earns. ``advantage_warmup`` grows beta linearly from 0 over
  that many rounds, so the first values are Q-learning's and an early leader's stretched gap
  cannot lock the greedy policy onto one action before there is anything to stretch.
- ``max_trees``: once the ensemble holds this many small trees, its oldest half (with anything
  distilled before) is distilled into ``base_``, a fixed-size boosted model of deeper trees fit
  to those trees' values on a reservoir sample of the states seen so far, so a run of 100,000
  episodes does not mean 100,000 trees read per step.

How the action enters the weak regressor ``h(s, a)`` (the paper leaves it open):

- ``"per_action"`` (default): one tree per action present in the data, each fit to the residuals
  of that action's transitions; ``h(s, a)`` reads the tree of ``a``.
- ``"shared"``: first one tree fit to every transition's residual and added to every action (it
  moves the state's value, not the choice), then per-action trees on what it left: each action's
  trees fit the action-specific part, learned from that action's rows alone.
- ``"feature"``: one tree over ``[x, onehot(a)]``, so the tree itself decides whether to spend a
  split on the action. Measured worse on Blackjack (``benchmarks/ablation_booster.py``): a
  one-row tree is a constant that moves every action's value at once.

The values of ``Q`` (and of the frozen target) on the buffered transitions are cached and updated
by each new tree alone, so a round costs one fit plus one pass of the new trees over the buffer's
states (within an episode a row's next state is the next row's state: only each episode's last
next state is read apart); a new episode's values are read in one pass over the trees, each of
its states once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geql.approximators.base import EpisodeWindow, QFunction, as_matrix, check_sizes
from geql.config import Interval, hyper
from geql.errors import ConfigError, CorruptFileError
from geql.registry import BuildContext
from geql.schedules import HarmonicSchedule, StepSizeParams
from geql.transitions import Transitions, row_argmax, row_max
from geql.trees import TreeEnsemble, gradient_boosting
from geql.trees._histogram import MAX_BINS, FeatureBins
from geql.trees._kernels import presort, slide_presort, split_presort
from geql.trees.ensemble import as_penalty

ACTION_ENCODINGS = ("per_action", "shared", "feature")
N_STEP_CUTS = ("greedy", "none")
# Upper bounds far beyond any use, so a typo fails at once instead of running for days.
AT_LEAST_0, AT_LEAST_1 = Interval(0, 10**8), Interval(1, 10**8)
PERSISTENT_NEEDS = "persistent_advantage needs advantage_learning > 0 and n_step = 1"


@dataclass(frozen=True)
class BoosterParams(StepSizeParams):
    """The booster's hyperparameters; the defaults are Algorithm 1's (the ``paper`` preset)."""

    max_depth: int = hyper(2, "depth of each regression tree", interval=Interval(1, 20), kind=int)
    action_encoding: str = hyper(
        "per_action", "how the action enters a tree", options=ACTION_ENCODINGS, kind=str
    )
    window: int = hyper(
        1, "fit on at least this many latest episodes", interval=AT_LEAST_1, kind=int
    )
    min_transitions: int = hyper(
        0, "fit on at least this many latest transitions", interval=AT_LEAST_0, kind=int
    )
    steps_per_tree: int = hyper(
        0,
        "a boosting round per this many steps (0: one per episode)",
        interval=AT_LEAST_0,
        kind=int,
    )
    target_every: int = hyper(
        0, "refresh a frozen target every k rounds (0: none)", interval=AT_LEAST_0, kind=int
    )
    double_q: bool = hyper(False, "Double-Q targets on the frozen target", kind=bool)
    target_warmup: int = hyper(
        0,
        "rounds over which the target period grows from 1 to target_every (0: from the start)",
        interval=AT_LEAST_0,
        kind=int,
    )
    target_per_episode: bool = hyper(
        False, "refresh the frozen target at the start of every episode's update", kind=bool
    )
    target_tolerance: float = hyper(
        0.0,
        "refresh the target early once the mean squared residual falls to this fraction of its "
        "value at the first round after a refresh (0: period only)",
        interval=Interval(0, 1, "left"),
    )
    balance_rounds: bool = hyper(
        False,
        "while the buffer is short of min_transitions, more rounds per step (at most one a step)",
        kind=bool,
    )
    batch_size: int = hyper(0, "random subsample per tree (0: all)", interval=AT_LEAST_0, kind=int)
    max_trees: int = hyper(
        0, "distil the oldest half past this many trees (0: no cap)", interval=AT_LEAST_0, kind=int
    )
    n_step: int = hyper(1, "n-step targets", interval=Interval(1, 1000), kind=int)
    n_step_cut: str = hyper(
        "greedy",
        "n-step targets stop at the first non-greedy action (Watkins) or never (uncorrected)",
        options=N_STEP_CUTS,
        kind=str,
    )
    huber_quantile: float = hyper(
        0.0, "clip residuals at this quantile (0: least squares)", interval=Interval(0, 1, "left")
    )
    max_bins: int = hyper(
        0,
        "histogram split search over at most this many bins per feature (0: exact splits)",
        interval=Interval(0, MAX_BINS),
        kind=int,
    )
    l2_regularization: float = hyper(
        0.0,
        "L2 penalty on leaf values, in samples: a leaf is sum / (count + lambda) (0: the mean)",
        interval=Interval(0, 10**8),
    )
    advantage_learning: float = hyper(
        0.0,
        "advantage learning: targets lose beta * (max_b T(s, b) - T(s, a)), stretching the "
        "action gaps 1 / (1 - beta) times (0: Q-learning)",
        interval=Interval(0, 1, "left"),
    )
    persistent_advantage: bool = hyper(
        False,
        "persistent advantage learning: no target below r + gamma T(s', a) (needs "
        "advantage_learning > 0 and n_step 1)",
        kind=bool,
    )
    advantage_warmup: int = hyper(
        0,
        "rounds over which advantage learning's beta grows from 0 to advantage_learning "
        "(0: the full beta from the start)",
        interval=AT_LEAST_0,
        kind=int,
    )

    def check(self, where: str) -> None:
        """Cross-field rules (the schedule's, Double-Q's need of a target, the bins)."""
        super().check(where)
        if self.max_bins == 1:
            raise ConfigError(f"{where}: max_bins must be 0 (exact splits) or >= 2, got 1")
        if self.double_q and not (self.target_every or self.target_per_episode):
            raise ConfigError(
                f"{where}: double_q needs a frozen target: set target_every >= 1 "
                "or target_per_episode"
            )
        if self.persistent_advantage and not (self.advantage_learning and self.n_step == 1):
            raise ConfigError(f"{where}: {PERSISTENT_NEEDS}")


# How the distilled part of a capped ensemble is fit: deeper trees, a short boosting run.
DISTILL_DEPTH = 6
DISTILL_TREES = 40
DISTILL_LEARNING_RATE = 0.3


def _follows(batch: Transitions) -> np.ndarray:
    """Whether each row's next state is the next row's state: within an episode, all but the last.

    Compared exactly, as the trees compare (``-0.0`` and ``0.0`` go the same way).
    """
    follows = np.zeros(len(batch), dtype=np.bool_)
    follows[:-1] = (batch.X2[:-1] == batch.X[1:]).all(axis=1)
    return follows


def n_step_targets(
    data: Transitions,
    left: np.ndarray,
    greedy_next: np.ndarray,
    next_value: np.ndarray,
    gamma: float,
    n: int,
    cut: bool = True,
) -> np.ndarray:
    """n-step Q-learning targets, cut at the first action that is not greedy (Watkins).

    Row ``i``'s target is ``r_i + gamma r_{i+1} + ... + gamma^k max_a' Q(x2_{i+k}, a')``: it
    follows the episode for up to ``n`` steps while each later action ``a_{i+j}`` is the greedy
    one (``greedy_next[i+j-1]``, the argmax of Q at ``x2_{i+j-1}``), so exploratory steps never
    leak into another action's value; a terminal step ends it with no bootstrap. ``left[i]`` is
    how many later rows the episode of row ``i`` has in ``data``. ``n = 1`` is Eq. 2's target.
    With ``cut=False`` every later action is followed (uncorrected n-step returns) and
    ``greedy_next`` is not read.
    """
    targets = data.R.copy()
    size = len(data)
    rows = np.arange(size)
    last = rows.copy()
    following = np.zeros(size, dtype=np.bool_)
    following[:-1] = left[:-1] > 0
    if cut:
        following[:-1] &= data.A[1:] == greedy_next[:-1]
    alive = np.ones(size, dtype=np.bool_)
    for k in range(1, n):
        ahead = np.minimum(rows + k, size - 1)
        alive &= (left >= k) & following[np.minimum(rows + k - 1, size - 1)]
        targets += np.where(alive, gamma**k * data.R[ahead], 0.0)
        last = np.where(alive, ahead, last)
    bootstrap = np.where(data.terminated[last], 0.0, next_value[last])
    return targets + gamma ** (last - rows + 1.0) * bootstrap


class BoostedQ(QFunction):
    """Q-function as a growing additive ensemble of small trees (GEQL)."""

    Params = BoosterParams

    def __init__(
        self,
        n_actions: int,
        n_features: int,
        gamma: float = 0.95,
        alpha: HarmonicSchedule | None = None,
        max_depth: int = 2,
        action_encoding: str = "per_action",
        window: int = 1,
        min_transitions: int = 0,
        steps_per_tree: int = 0,
        target_every: int = 0,
        double_q: bool = False,
        batch_size: int = 0,
        max_trees: int = 0,
        n_step: int = 1,
        huber_quantile: float = 0.0,
        max_bins: int = 0,
        target_per_episode: bool = False,
        n_step_cut: str = "greedy",
        target_warmup: int = 0,
        balance_rounds: bool = False,
        target_tolerance: float = 0.0,
        l2_regularization: float = 0.0,
        advantage_learning: float = 0.0,
        persistent_advantage: bool = False,
        advantage_warmup: int = 0,
        reservoir_size: int = 5000,
        seed: int | np.random.SeedSequence | None = None,
    ) -> None:
        check_sizes(n_actions, n_features, gamma)
        if n_step_cut not in N_STEP_CUTS:
            raise ConfigError(f"n_step_cut must be one of {N_STEP_CUTS}, got {n_step_cut!r}")
        if action_encoding not in ACTION_ENCODINGS:
            raise ConfigError(
                f"action_encoding must be one of {ACTION_ENCODINGS}, got {action_encoding!r}"
            )
        for name, value, low in (
            ("max_depth", max_depth, 1),
            ("window", window, 1),
            ("min_transitions", min_transitions, 0),
            ("steps_per_tree", steps_per_tree, 0),
            ("target_every", target_every, 0),
            ("batch_size", batch_size, 0),
            ("max_trees", max_trees, 0),
            ("n_step", n_step, 1),
            ("reservoir_size", reservoir_size, 1),
            ("max_bins", max_bins, 0),
            ("target_warmup", target_warmup, 0),
            ("advantage_warmup", advantage_warmup, 0),
        ):
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
                raise ConfigError(f"{name} must be an integer >= {low}, got {value!r}")
        if double_q and not (target_every or target_per_episode):
            raise ConfigError(
                "double_q needs a frozen target: set target_every >= 1 or target_per_episode"
            )
        if max_trees and max_trees < 4 * n_actions:
            raise ConfigError(
                f"max_trees must be 0 (no cap) or >= {4 * n_actions} for {n_actions} actions, "
                f"got {max_trees}"
            )
        self.n_actions = int(n_actions)
        self.n_features = int(n_features)
        self.gamma = float(gamma)
        self.alpha = alpha or HarmonicSchedule(0.15, 0.04)
        self.max_depth = int(max_depth)
        self.action_encoding = action_encoding
        self.window = int(window)
        self.min_transitions = int(min_transitions)
        self.steps_per_tree = int(steps_per_tree)
        self.target_every = int(target_every)
        self.target_per_episode = bool(target_per_episode)
        self.target_warmup = int(target_warmup)
        self.balance_rounds = bool(balance_rounds)
        if not 0.0 <= target_tolerance < 1.0:
            raise ConfigError(f"target_tolerance must be in [0, 1), got {target_tolerance}")
        self.target_tolerance = float(target_tolerance)
        self._residual_at_refresh = np.inf  # mean squared residual at the round after a refresh
        self._fit_closely = False  # that residual has shrunk to target_tolerance of it
        self._refreshed_at = 0  # the round the target was last refreshed
        self.double_q = bool(double_q)
        self.batch_size = int(batch_size)
        self.max_trees = int(max_trees)
        self.n_step = int(n_step)
        self.n_step_cut = n_step_cut
        if not 0.0 <= huber_quantile < 1.0:
            raise ConfigError(f"huber_quantile must be in [0, 1), got {huber_quantile}")
        self.huber_quantile = float(huber_quantile)
        if max_bins == 1 or max_bins > MAX_BINS:
            raise ConfigError(f"max_bins must be 0 or in [2, {MAX_BINS}], got {max_bins}")
        self.max_bins = int(max_bins)
        self.l2 = as_penalty(l2_regularization)
        if isinstance(advantage_learning, bool) or not 0.0 <= advantage_learning < 1.0:
            raise ConfigError(f"advantage_learning must be in [0, 1), got {advantage_learning!r}")
        self.advantage_learning = float(advantage_learning)
        if persistent_advantage and not (advantage_learning and n_step == 1):
            raise ConfigError(PERSISTENT_NEEDS)
        self.persistent_advantage = bool(persistent_advantage)
        self.advantage_warmup = int(advantage_warmup)
        self._bins: FeatureBins | None = None
        self._binned_at = 0  # transitions seen when the cuts were last placed
        self.reservoir_size = int(reservoir_size)
        self._rng = np.random.default_rng(seed)
        self._recent = EpisodeWindow(window, min_transitions)
        self._rounds = 0
        self._seen_transitions = 0
        self.trees_fitted_ = 0  # every small tree ever fit, distilled or not
        # Times the frozen target became Q: each is one Bellman backup, so from Q = 0 the values
        # span at most one step more than this ahead (see ``scalars``).
        self.target_refreshes_ = 0
        self._target_trees = 0
        self._cache: dict[str, np.ndarray] | None = None
        self._lone_next: np.ndarray | None = None  # see _extend_cache
        self._order: np.ndarray | None = None  # the buffer's presort (exact splits)
        self._reservoir = np.empty((0, n_features))
        self._seen = 0
        self.base_: TreeEnsemble | None = None  # the distilled oldest trees (with max_trees)
        # Snapshots (see ``snapshot``): the id of the ensemble's first tree among every tree it
        # ever held, and the first token still valid (models before a distillation are gone).
        self._first_tree_id = 0
        self._valid_from = 0
        if action_encoding != "feature":
            self.ensemble_ = TreeEnsemble(n_features, n_outputs=n_actions, max_depth=max_depth)
        else:
            self.ensemble_ = TreeEnsemble(n_features + n_actions, n_outputs=1, max_depth=max_depth)
            self._eye = np.eye(n_actions)

    @classmethod
    def from_params(cls, params: BoosterParams, context: BuildContext) -> BoostedQ:
        """The booster for ``context``'s env and featurizer (the registry's builder)."""
        return cls(
            context.n_actions,
            context.n_features,
            context.gamma,
            params.alpha(),
            params.max_depth,
            params.action_encoding,
            params.window,
            params.min_transitions,
            params.steps_per_tree,
            params.target_every,
            params.double_q,
            params.batch_size,
            params.max_trees,
            params.n_step,
            params.huber_quantile,
            params.max_bins,
            target_per_episode=params.target_per_episode,
            n_step_cut=params.n_step_cut,
            target_warmup=params.target_warmup,
            balance_rounds=params.balance_rounds,
            target_tolerance=params.target_tolerance,
            l2_regularization=params.l2_regularization,
            advantage_learning=params.advantage_learning,
            persistent_advantage=params.persistent_advantage,
            advantage_warmup=params.advantage_warmup,
            seed=context.seed_sequence(5),
        )

    @property
    def frozen_target(self) -> bool:
        """Whether targets read a frozen copy of Q (``target_every`` or ``target_per_episode``)."""
        return bool(self.target_every or self.target_per_episode)

    @property
    def n_trees(self) -> int:
        return self.ensemble_.n_trees

    # -- reading Q ----------------------------------------------------------------------------
    def _with_actions(self, X: np.ndarray) -> np.ndarray:
        """Rows ``[x, onehot(a)]`` for every row of ``X`` and every action, action-major."""
        n = len(X)
        tiled = np.tile(X, (self.n_actions, 1))
        onehots = np.repeat(self._eye, n, axis=0)
        return np.hstack([tiled, onehots])

    def _values_of(self, X: np.ndarray, start: int, stop: int, bias: bool) -> np.ndarray:
        """Trees ``start..stop-1`` summed (plus the bias if ``bias``) at every row and action."""
        X = as_matrix(X, self.n_features)
        ensemble = self.ensemble_
        if self.action_encoding != "feature":
            return ensemble.predict_range(X, start, stop, bias)
        flat = ensemble.predict_range(self._with_actions(X), start, stop, bias)[:, 0]
        return flat.reshape(self.n_actions, len(X)).T.copy()

    def values(self, X: np.ndarray) -> np.ndarray:
        values = self._values_of(X, 0, self.ensemble_.n_trees, True)
        if self.base_ is not None:
            values += self._base_values(X)
        return values

    def values_row(self, x: np.ndarray) -> np.ndarray:
        if self.action_encoding == "feature":
            return self.values(x.reshape(1, -1))[0]
        if self.base_ is None:
            return self.ensemble_.predict_row(x)
        return self.ensemble_.predict_row(x) + self.base_.predict_row(x)

    # -- snapshots ----------------------------------------------------------------------------
    def snapshot(self) -> int:
        """The model as it is now: the id, among every tree the ensemble ever held, of its end.

        Trees are only ever appended between distillations, so the model a token names is the
        ensemble's first ``token - first id`` trees (and the distilled part), read without a
        copy; a distillation changes the distilled part and the first trees, so every earlier
        token becomes invalid.
        """
        return self._first_tree_id + self.ensemble_.n_trees

    def snapshot_valid(self, token: int) -> bool:
        return self._valid_from <= token <= self.snapshot()

    def values_row_at(self, x: np.ndarray, token: int) -> np.ndarray:
        if not self.snapshot_valid(token):
            raise ValueError(f"snapshot {token} is no longer valid")
        count = token - self._first_tree_id
        if self.action_encoding == "feature":
            values = self._values_of(x.reshape(1, -1), 0, count, True)[0]
        else:
            values = self.ensemble_.predict_row(x, count)
        if self.base_ is not None:
            values = values + self.base_.predict_row(x)
        return values

    def scalars(self, t: int) -> dict[str, float]:
        """Episode ``t``'s step size, the trees the model reads and the target's refreshes.

        ``target_refreshes`` is reported under a frozen target only. Each refresh is one
        Bellman backup: starting from Q = 0, after ``k`` refreshes the values see at most
        ``k + 1`` steps ahead (``|Q| <= r_max (1 - gamma**(k + 1)) / (1 - gamma)``), so a task
        whose decisions pay off ``d`` steps later needs about ``d`` refreshes
        (``benchmarks/value_horizon.py``).
        """
        scalars = {"step_size": self.alpha(t), "trees": float(self.ensemble_.n_trees)}
        if self.frozen_target:
            scalars["target_refreshes"] = float(self.target_refreshes_)
        return scalars

    # -- learning -----------------------------------------------------------------------------
    def update(self, batch: Transitions, t: int) -> None:
        """Fit ``h`` to the TD residuals of the recent data (Eq. 2) and add it with ``alpha_t``."""
        if len(batch) == 0:
            return
        self._remember_states(batch.X)
        self._extend_cache(batch)
        if self.target_per_episode:
            self._refresh_target()
        rounds = self._rounds_for(len(batch))
        alpha_t = self.alpha(t)
        data = self._data
        # Every round of this update fits the same rows unless they are subsampled: sort them once.
        same_rows = not (self.batch_size and len(data) > self.batch_size)
        self._groups = self._row_groups(np.arange(len(data))) if same_rows else None
        for _ in range(rounds):
            self._boost_round(alpha_t)
            if self.max_trees and self.ensemble_.n_trees >= self.max_trees:
                self._distill_oldest_half()

    def _rounds_for(self, steps: int) -> int:
        """Boosting rounds for an episode of ``steps`` steps, the buffer already holding it.

        One per episode, or one per ``steps_per_tree`` steps. With ``balance_rounds``, while the
        buffer holds fewer than ``min_transitions`` rows a round fits fewer rows, so an episode
        gets proportionally more rounds (at most one per step): every step buys the same fitting
        work, rows times rounds, as it does once the buffer is full.
        """
        if not self.steps_per_tree:
            return 1
        rounds = -(-steps // self.steps_per_tree)
        held = len(self._data)
        if self.balance_rounds and self.min_transitions > held:
            work = steps * self.min_transitions
            rounds = max(rounds, min(steps, -(-work // (self.steps_per_tree * held))))
        return rounds

    def _extend_cache(self, batch: Transitions) -> None:
        """Add ``batch`` to the window and the values of Q (and its frozen target) at its rows."""
        previous = self._cache
        data = self._recent.add(batch)
        n_trees = self.ensemble_.n_trees
        follows = _follows(batch)
        Q, Q2, T2, T = self._batch_values(batch, follows)
        new = {
            "left": np.arange(len(batch) - 1, -1, -1, dtype=np.float64),
            "Q": Q,
            "Q2": Q2,
            "T2": T2,
            "follows": follows,
        }
        if self.advantage_learning and self.frozen_target:
            new["T"] = T  # the frozen target at each row's own state
        if self._bins is not None:
            new["codes"] = self._bins.codes(self._split_features(batch))
        kept = len(data) - len(batch)
        if previous is None or kept == 0:
            cached = new
        else:
            cached = {
                key: np.concatenate([previous[key][len(previous[key]) - kept :], value])
                for key, value in new.items()
            }
        # Rows whose next state is not the next row's state (about one per episode): only their
        # next states are read through each round's new trees (see _after_round).
        self._lone_next = np.flatnonzero(~cached["follows"])
        self._cache = cached | {"n_trees": np.array(n_trees)}
        self._data = data
        if not self.max_bins and self.action_encoding != "feature":
            self._slide_order(batch, kept)
        self._seen_transitions += len(batch)
        since = self._seen_transitions - self._binned_at
        if self.max_bins and (self._bins is None or since >= min(self._binned_at, len(data))):
            self._place_cuts()

    def _batch_values(
        self, batch: Transitions, follows: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``Q`` at ``X`` and ``X2`` and the frozen target at ``X2`` and ``X``, in one pass.

        The target is the distilled part (fixed between distillations, each of which refreshes
        the target) and the ensemble's first trees, read on the way. Within an episode ``X2[i]``
        is ``X[i + 1]``: each distinct state is evaluated once. Equal to ``values(X)``,
        ``values(X2)`` and the target's values computed apart, to the last bit (one pass over
        the trees gives both, so the target at ``X`` costs nothing more). ``follows`` is
        ``_follows(batch)`` when the caller has it already.
        """
        X, X2 = batch.X, batch.X2
        n = len(X)
        fresh = np.flatnonzero(~(_follows(batch) if follows is None else follows))
        at = np.arange(1, n + 1)
        at[fresh] = n + np.arange(len(fresh))
        states = np.concatenate([X, X2[fresh]])
        if self.action_encoding != "feature":
            values, target = self.ensemble_.predict_with_prefix(states, self._target_trees)
        else:
            flat, flat_target = self.ensemble_.predict_with_prefix(
                self._with_actions(states), self._target_trees
            )
            shape = (self.n_actions, len(states))
            values = flat[:, 0].reshape(shape).T.copy()
            target = flat_target[:, 0].reshape(shape).T.copy()
        base = self._base_values(states)
        if self.base_ is not None:
            values += base
        target += base
        return values[:n], values[at], target[at], target[:n]

    def _slide_order(self, batch: Transitions, kept: int) -> None:
        """Keep ``self._order``, the stable sort of every column of the buffer, up to date.

        The rows that left the window are dropped from each column's order, the rest shift
        down, and the new episode's rows (sorted alone) are merged in after any equal value:
        what ``presort`` of the whole buffer gives (a stable sort: equal values in row order),
        bit for bit, for O(n) per column instead of a sort of all n rows after every episode.
        """
        X = self._data.X
        if self._order is None or kept == 0:
            self._order = presort(np.ascontiguousarray(X))
            return
        dropped = self._order.shape[1] - kept
        fresh = presort(np.ascontiguousarray(batch.X)) + kept
        self._order = slide_presort(self._order, dropped, np.ascontiguousarray(X), fresh)

    def _split_features(self, data: Transitions) -> np.ndarray:
        """The features a tree splits on: ``x``, or ``[x, onehot(a)]`` for ``"feature"``."""
        if self.action_encoding == "feature":
            return np.hstack([data.X, self._eye[data.A]])
        return data.X

    def _place_cuts(self) -> None:
        """Place the histogram cuts on the buffered rows and recode them all.

        Called when the transitions seen since the last placement reach the smaller of those
        seen before it and the buffer's size: the cuts follow the growing buffer closely early
        on and are re-placed once per turnover of the buffer later, so recoding costs O(1) per
        transition.
        """
        X = self._split_features(self._data)
        self._bins = FeatureBins(X.shape[1], self.max_bins).fit(X)
        self._cache["codes"] = self._bins.codes(X)
        self._binned_at = self._seen_transitions

    def _row_groups(self, rows: np.ndarray) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
        """(output, buffer rows, their X, its presort) for each tree a round fits on ``rows``.

        Output -1 is the shared tree (every row, added to every action); ``"feature"`` has one
        group over ``[x, onehot(a)]``, output 0. With histogram splits nothing is sorted: X and
        the presort are None and the fit reads the buffer's bin codes.
        """
        data = self._data
        every = len(rows) == len(data)  # rows are sorted and distinct: then they are all rows
        A = data.A if every else data.A[rows]
        if self._bins is not None:
            outputs = [0] if self.action_encoding == "feature" else []
            if self.action_encoding == "shared":
                outputs.append(-1)
            groups = [(output, rows, None, None) for output in outputs]
            if self.action_encoding != "feature":
                groups += [(int(a), rows[A == a], None, None) for a in np.unique(A)]
            return groups
        X_rows = data.X if every else data.X[rows]
        if self._order is not None and every:
            return self._groups_from_order(X_rows, A)
        if self.action_encoding == "feature":
            X_sa = np.ascontiguousarray(np.hstack([X_rows, self._eye[A]]))
            return [(0, rows, X_sa, presort(X_sa))]
        groups = []
        if self.action_encoding == "shared":
            X_rows = np.ascontiguousarray(X_rows)
            groups.append((-1, rows, X_rows, presort(X_rows)))
        for action in np.unique(A):
            mine = rows[A == action]
            X = np.ascontiguousarray(data.X[mine])
            groups.append((int(action), mine, X, presort(X)))
        return groups

    def _groups_from_order(self, X: np.ndarray, A: np.ndarray) -> list:
        """``_row_groups`` of the whole buffer, each group's sort read off the buffer's.

        Filtering a stable sort to one action's rows keeps it stable, so each group's order is
        ``presort`` of its rows exactly.
        """
        rows = np.arange(len(X))
        groups = []
        if self.action_encoding == "shared":
            groups.append((-1, rows, np.ascontiguousarray(X), self._order))
        flat, counts = split_presort(self._order, A, self.n_actions)
        start = 0
        for action, count in enumerate(counts):
            if count:
                mine = rows[A == action]
                sub = flat[start : start + X.shape[1] * count].reshape(X.shape[1], count)
                groups.append((action, mine, np.ascontiguousarray(X[mine]), sub))
            start += X.shape[1] * count
        return groups

    def _next_values(self) -> np.ndarray:
        """``max_a' Q(x2, a')`` as the targets read it: current, frozen target, or Double-Q."""
        cache = self._cache
        if not self.frozen_target:
            return row_max(cache["Q2"])
        if not self.double_q:
            # Fixed between refreshes and new episodes: taken once, not at every round.
            if "T2max" not in cache:
                cache["T2max"] = row_max(cache["T2"])
            return cache["T2max"]
        chosen = row_argmax(cache["Q2"])
        return cache["T2"][np.arange(len(chosen)), chosen]

    def _action_gaps(self) -> np.ndarray:
        """``max_b T(s, b) - T(s, a)`` at every row: how far its action is below the greedy one.

        ``T`` is the frozen target, fixed between refreshes and new episodes (taken once, as the
        next values), or the current ``Q`` without one.
        """
        cache = self._cache
        frozen = self.frozen_target
        if frozen and "gaps" in cache:
            return cache["gaps"]
        T = cache["T"] if frozen else cache["Q"]
        gaps = row_max(T) - T[np.arange(len(T)), self._data.A]
        if frozen:
            cache["gaps"] = gaps
        return gaps

    def _boost_round(self, alpha_t: float) -> None:
        data, cache = self._data, self._cache
        rows = np.arange(len(data))
        if self.n_step == 1:
            bootstrap = np.where(data.terminated, 0.0, self._next_values())
            targets = data.R + self.gamma * bootstrap
        else:
            cut = self.n_step_cut == "greedy"
            greedy_next = row_argmax(cache["Q2"]) if cut else data.A
            targets = n_step_targets(
                data, cache["left"], greedy_next, self._next_values(), self.gamma, self.n_step, cut
            )
        if self.advantage_learning:
            lowered = targets - self.advantage_beta() * self._action_gaps()
            if self.persistent_advantage:  # n_step 1: targets are r + gamma max_a' T(s', a')
                kept = (cache["T2"] if self.frozen_target else cache["Q2"])[rows, data.A]
                stay = data.R + self.gamma * np.where(data.terminated, 0.0, kept)
                lowered = np.maximum(lowered, stay)
            targets = lowered
        residuals = targets - cache["Q"][rows, data.A]
        self._note_residual(residuals)
        groups = self._groups
        if groups is None:  # a fresh subsample this round
            rows = np.sort(self._rng.choice(len(data), self.batch_size, replace=False))
            groups = self._row_groups(rows)
        if self.huber_quantile:
            residuals[rows] = self._clip(residuals[rows])
        first = self.ensemble_.n_trees
        for output, members, X, order in groups:
            if output < 0 and len(members) == len(residuals):  # every row, in order
                residuals -= alpha_t * self._fit_shared_tree(X, members, residuals, alpha_t, order)
            elif output < 0:
                residuals[members] -= alpha_t * self._fit_shared_tree(
                    X, members, residuals[members], alpha_t, order
                )
            elif X is None:
                self.ensemble_.fit_tree_binned(
                    self._bins, cache["codes"], members, residuals[members], alpha_t, output,
                    l2_regularization=self.l2,
                )  # fmt: skip
            else:
                self.ensemble_.fit_tree(
                    X, residuals[members], weight=alpha_t, output=output, presorted=order,
                    l2_regularization=self.l2,
                )  # fmt: skip
        self._after_round(first)

    def _clip(self, residuals: np.ndarray) -> np.ndarray:
        # The negative gradient of the Huber loss, its threshold a quantile of the residuals'
        # sizes (as scikit-learn's Huber boosting): robust to a few huge TD errors, and still
        # invariant to the reward scale.
        delta = np.quantile(np.abs(residuals), self.huber_quantile)
        return np.clip(residuals, -delta, delta)

    def _after_round(self, first: int) -> None:
        """Move the cached values by the trees ``first..`` just added; refresh the target."""
        data, cache = self._data, self._cache
        last = self.ensemble_.n_trees
        self.trees_fitted_ += last - first
        added = self._values_of(data.X, first, last, False)
        cache["Q"] += added
        # Q2 at a row whose next state is the next row's state moves by what that row's Q moves
        # by (the same state through the same trees: the same bits), so only the other rows'
        # next states, about one per episode, are read through the new trees.
        others = self._lone_next
        added2 = np.empty_like(added)
        added2[:-1] = added[1:]  # what every following row takes (a shift, not a gather)
        added2[others] = self._values_of(data.X2[others], first, last, False)
        cache["Q2"] += added2
        self._rounds += 1
        due = self._rounds - self._refreshed_at >= self.target_period()
        if self.target_every and (due or self._fit_closely):
            self._refresh_target()

    def _note_residual(self, residuals: np.ndarray) -> None:
        """With ``target_tolerance``: refresh once the target is fit that closely (next round)."""
        if not (self.target_every and self.target_tolerance):
            return
        size = float(np.mean(residuals**2))
        if self._rounds == self._refreshed_at:
            self._residual_at_refresh = size
        elif size <= self.target_tolerance * self._residual_at_refresh:
            self._fit_closely = True

    def advantage_beta(self) -> float:
        """Advantage learning's beta this round (``advantage_learning`` after the warm-up)."""
        if not self.advantage_warmup or self._rounds >= self.advantage_warmup:
            return self.advantage_learning
        return self.advantage_learning * self._rounds / self.advantage_warmup

    def target_period(self) -> int:
        """Rounds between refreshes of the frozen target now (``target_every`` after warm-up)."""
        if not self.target_warmup or self._rounds >= self.target_warmup:
            return self.target_every
        return max(1, -(-self.target_every * self._rounds // self.target_warmup))

    def _refresh_target(self) -> None:
        """The frozen target becomes the current ``Q`` (its trees: all there are now)."""
        self._target_trees = self.ensemble_.n_trees
        self.target_refreshes_ += 1
        self._cache["T2"] = self._cache["Q2"].copy()
        self._cache.pop("T2max", None)
        if self.advantage_learning:
            self._cache["T"] = self._cache["Q"].copy()
            self._cache.pop("gaps", None)
        self._refreshed_at = self._rounds
        self._fit_closely = False

    def _fit_shared_tree(
        self,
        X: np.ndarray | None,
        members: np.ndarray,
        residuals: np.ndarray,
        alpha_t: float,
        order: np.ndarray | None,
    ) -> np.ndarray:
        """Fit one tree to every row's residual and add it to every action; return its fit."""
        ensemble = self.ensemble_
        fit = np.empty(len(members))
        if X is None:
            codes = self._cache["codes"]
            ensemble.fit_tree_binned(
                self._bins, codes, members, residuals, alpha_t, 0, fit, l2_regularization=self.l2
            )
        else:
            ensemble.fit_tree(
                X, residuals, weight=alpha_t, output=0, presorted=order, pred=fit,
                l2_regularization=self.l2,
            )  # fmt: skip
            # What the added tree predicts, alpha_t * fit, over alpha_t: the fit as every later
            # step reads it (the tree's scaled leaves are what Q holds), to the last bit.
            fit = (0.0 + fit * alpha_t) / alpha_t
        feature, threshold, leaf, _ = ensemble.tree(ensemble.n_trees - 1)
        for action in range(1, self.n_actions):
            ensemble.add_tree(feature, threshold, leaf, output=action)
        return fit

    # -- a bounded model in long runs ---------------------------------------------------------
    def _remember_states(self, X: np.ndarray) -> None:
        """Keep a uniform reservoir sample of every state seen (what distillation fits on)."""
        if not self.max_trees:
            return
        room = self.reservoir_size - len(self._reservoir)
        if room > 0:  # still filling: the first rows are kept as they come
            self._reservoir = np.vstack([self._reservoir, X[:room]])
            self._seen += min(room, len(X))
            X = X[room:]
        for x in X:
            self._seen += 1
            slot = int(self._rng.integers(self._seen))
            if slot < self.reservoir_size:
                self._reservoir[slot] = x

    def _distill_oldest_half(self) -> None:
        """Fold the oldest half of the trees, with what was distilled before, into ``base_``.

        ``base_`` is refit from scratch (least-squares boosting of deeper trees) to the values of
        the part it replaces on the reservoir of visited states; the cached values on the buffer
        follow the change exactly, and the frozen target is refreshed to the new ``Q``.
        """
        ensemble, states, data = self.ensemble_, self._reservoir, self._data
        half = ensemble.n_trees // 2

        def replaced(X: np.ndarray) -> np.ndarray:
            return self._base_values(X) + self._values_of(X, 0, half, False)

        old = replaced(states)
        before_q, before_q2 = replaced(data.X), replaced(data.X2)
        base = TreeEnsemble(self.n_features, self.n_actions, DISTILL_DEPTH)
        for action in range(self.n_actions):
            gradient_boosting(
                states, old[:, action], DISTILL_TREES, DISTILL_LEARNING_RATE, DISTILL_DEPTH,
                n_outputs=self.n_actions, output=action, ensemble=base,
            )  # fmt: skip
        self.base_ = base
        ensemble.discard_first(half)
        self._first_tree_id += half
        self._valid_from = self.snapshot()
        cache = self._cache
        cache["Q"] += self._base_values(data.X) - before_q
        cache["Q2"] += self._base_values(data.X2) - before_q2
        self._refresh_target()

    def _base_values(self, X: np.ndarray) -> np.ndarray:
        if self.base_ is None:
            return np.zeros((len(X), self.n_actions))
        return self.base_.predict(as_matrix(X, self.n_features))

    # -- persistence --------------------------------------------------------------------------
    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        arrays = self.ensemble_.to_arrays(f"{prefix}ensemble_")
        arrays[f"{prefix}snapshot_ids"] = np.array([self._first_tree_id, self._valid_from])
        if self.base_ is not None:
            arrays |= self.base_.to_arrays(f"{prefix}base_")
        return arrays

    def load_arrays(self, arrays: dict[str, np.ndarray], prefix: str = "") -> None:
        ensemble = TreeEnsemble.from_arrays(arrays, f"{prefix}ensemble_")
        if (ensemble.n_features, ensemble.n_outputs) != (
            self.ensemble_.n_features,
            self.ensemble_.n_outputs,
        ):
            raise ConfigError("saved booster ensemble does not match the agent's feature sizes")
        self.ensemble_ = ensemble
        self.base_ = None
        if f"{prefix}base_meta" in arrays:
            self.base_ = TreeEnsemble.from_arrays(arrays, f"{prefix}base_")
        self._target_trees = ensemble.n_trees
        # Files written before snapshots were kept: the loaded model is the only valid one.
        ids = arrays.get(f"{prefix}snapshot_ids")
        first, valid = (0, ensemble.n_trees) if ids is None else (int(ids[0]), int(ids[1]))
        if ids is not None and not (0 <= first and first <= valid <= first + ensemble.n_trees):
            raise CorruptFileError(f"saved booster snapshot ids {ids.tolist()} are inconsistent")
        self._first_tree_id, self._valid_from = first, valid
        self._cache = None
        self._bins = None
        self._order = None
