"""The booster's hyperparameters, each declared and validated here once.

What each changes from Algorithm 1 and why is in its field's doc and in the README's
hyperparameter table; ``benchmarks/ablation_defaults.py`` and ``benchmarks/ablation_booster.py``
measure them.
"""

from __future__ import annotations

from dataclasses import dataclass

from geql.config import Interval, hyper
from geql.errors import ConfigError
from geql.schedules import StepSizeParams
from geql.trees import MAX_BINS

# How the action enters a tree: "per_action", a tree per action fit to that action's rows;
# "shared", first one tree on every row added to every action (it moves the state's value, not
# the choice), then per-action trees on what it left; "feature", one tree over [x, onehot(a)],
# which decides itself whether to spend a split on the action.
ACTION_ENCODINGS = ("per_action", "shared", "feature")
# Upper bounds far beyond any use, so a typo fails at once instead of running for days.
AT_LEAST_0, AT_LEAST_1 = Interval(0, 10**8), Interval(1, 10**8)
PERSISTENT_NEEDS = "persistent_advantage needs advantage_learning > 0 and n_step = 1"


@dataclass(frozen=True)
class BoosterParams(StepSizeParams):
    """The booster's hyperparameters; the defaults are Algorithm 1's (the ``paper`` preset).

    Algorithm 1 as written fits one small tree per episode on that episode's TD residuals and
    discards the episode (``window=1``, ``min_transitions=0``, ``steps_per_tree=0``,
    ``target_every=0``). The other fields change what each tree sees (``min_transitions``,
    ``batch_size``), how many trees an episode adds (``steps_per_tree``), what the targets read
    (``target_every``, ``target_warmup``, ``double_q``, ``n_step``, ``advantage_learning``,
    ``persistent_advantage``), how a tree is fit (``huber_quantile``, ``l2_regularization``,
    ``max_bins``) and how large the model may grow (``max_trees``).
    """

    max_depth: int = hyper(
        2, "depth of each regression tree", interval=Interval(1, 20), kind=int, search=(1, 6)
    )
    action_encoding: str = hyper(
        "per_action", "how the action enters a tree", options=ACTION_ENCODINGS, kind=str
    )
    window: int = hyper(
        1, "fit on at least this many latest episodes", interval=AT_LEAST_1, kind=int
    )
    min_transitions: int = hyper(
        0,
        "fit on at least this many latest transitions",
        interval=AT_LEAST_0,
        kind=int,
        search=(1_000, 100_000),
        log=True,
    )
    steps_per_tree: int = hyper(
        0,
        "a boosting round per this many steps (0: one per episode)",
        interval=AT_LEAST_0,
        kind=int,
        search=(5, 100),
        log=True,
    )
    target_every: int = hyper(
        0,
        "refresh a frozen target every k rounds (0: none)",
        interval=AT_LEAST_0,
        kind=int,
        search=(1, 100),
        log=True,
    )
    double_q: bool = hyper(False, "Double-Q targets on the frozen target", kind=bool)
    target_warmup: int = hyper(
        0,
        "rounds over which the target period grows from 1 to target_every (0: from the start)",
        interval=AT_LEAST_0,
        kind=int,
    )
    batch_size: int = hyper(0, "random subsample per tree (0: all)", interval=AT_LEAST_0, kind=int)
    max_trees: int = hyper(
        0, "distil the oldest half past this many trees (0: no cap)", interval=AT_LEAST_0, kind=int
    )
    n_step: int = hyper(
        1,
        "n-step targets, cut at the first non-greedy action (Watkins)",
        interval=Interval(1, 1000),
        kind=int,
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
        search=(0.1, 1000.0),
        log=True,
    )
    advantage_learning: float = hyper(
        0.0,
        "advantage learning: targets lose beta * (max_b T(s, b) - T(s, a)), stretching the "
        "action gaps 1 / (1 - beta) times (0: Q-learning)",
        interval=Interval(0, 1, "left"),
        search=(0.0, 0.95),
    )
    persistent_advantage: bool = hyper(
        False,
        "persistent advantage learning: no target below r + gamma T(s', a) (needs "
        "advantage_learning > 0 and n_step 1)",
        kind=bool,
        search=False,  # valid only with advantage_learning > 0: the preset's value is kept
    )

    def check(self, where: str) -> None:
        """Cross-field rules (the schedule's, Double-Q's need of a target, the bins)."""
        super().check(where)
        if self.max_bins == 1:
            raise ConfigError(f"{where}: max_bins must be 0 (exact splits) or >= 2, got 1")
        if self.double_q and not self.target_every:
            raise ConfigError(f"{where}: double_q needs a frozen target: set target_every >= 1")
        if self.persistent_advantage and not (self.advantage_learning and self.n_step == 1):
            raise ConfigError(f"{where}: {PERSISTENT_NEEDS}")

    @property
    def frozen_target(self) -> bool:
        """Whether targets read a frozen copy of Q."""
        return bool(self.target_every)
