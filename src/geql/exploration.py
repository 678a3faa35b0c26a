"""Exploration strategies: epsilon-uniform and IAUU (paper section 3.3).

Both act greedily with probability ``1 - epsilon_t`` and explore otherwise. epsilon-uniform
explores with a uniformly random action; IAUU (*information acquisition under uncertainty*)
samples from the Gibbs distribution ``p(a | s) ∝ exp(-rho * M(phi(s), a))`` over a count table
``M`` of how often each action was taken in each cluster of a state-collapsing function ``phi``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from geql.config import Interval, hyper
from geql.errors import ConfigError
from geql.evaluation import random_states
from geql.registry import BuildContext
from geql.schedules import EpsilonParams, HarmonicSchedule

# The IAUU collapser's random stream (a fixed spawn key of the agent's seed).
COLLAPSER_SEED_KEY = 11


def greedy_action(q_row: np.ndarray, rng: np.random.Generator) -> int:
    """``argmax_a Q(s, a)`` with ties broken uniformly at random (an untrained Q is all ties)."""
    # Plain Python on the short list beats numpy's per-call overhead for a handful of actions.
    values = q_row.tolist()
    top = max(values)
    n_top = values.count(top)
    if n_top == 1:
        return values.index(top)
    ties = [a for a, v in enumerate(values) if v == top]
    return ties[int(rng.integers(n_top))]


def gibbs_probabilities(counts: np.ndarray, rho: float) -> np.ndarray:
    """``p(a) ∝ exp(-rho * counts[a])``, computed stably by shifting by the smallest count."""
    logits = -rho * (counts - counts.min())
    weights = np.exp(logits)
    return weights / weights.sum()


class Explorer(ABC):
    """How an agent picks its action each step; subclasses set ``Params`` and ``from_params``."""

    n_actions: int
    Params: type

    @classmethod
    @abstractmethod
    def from_params(cls, params: EpsilonParams, context: BuildContext) -> Explorer:
        """Build the explorer from validated parameters for ``context``'s agent."""

    @abstractmethod
    def choose(self, x: np.ndarray, q_row: np.ndarray, t: int, rng: np.random.Generator) -> int:
        """Pick the action in state features ``x`` given ``Q(x, .)`` during episode ``t``."""

    def sample(self, x: np.ndarray, q_row: np.ndarray, t: int, rng: np.random.Generator) -> int:
        """An action drawn as :meth:`choose` would draw it, but learning nothing from it.

        What ``predict(obs, deterministic=False)`` acts with: the exploration policy as it
        stands, leaving what the explorer counts (IAUU's table) as it was. An explorer that
        learns inside ``choose`` overrides this; the default refuses, naming the class.
        """
        raise NotImplementedError(
            f"{type(self).__name__} does not say how to sample an action without learning "
            "(implement Explorer.sample); use predict(obs, deterministic=True)"
        )

    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        """What the explorer learned (nothing by default)."""
        return {}

    def scalars(self, t: int) -> dict[str, float]:
        """What to log about exploration in episode ``t`` (none by default)."""
        return {}

    def load_arrays(self, arrays: dict[str, np.ndarray], prefix: str = "") -> None:  # noqa: B027 - a hook, a no-op unless overridden
        """Restore what :meth:`to_arrays` wrote (nothing by default)."""


@dataclass(frozen=True)
class IAUUParams(EpsilonParams):
    """IAUU's hyperparameters: the epsilon schedule, the Gibbs temperature and ``phi``."""

    rho: float = hyper(
        1.0, "Gibbs temperature", interval=Interval(0, 1e6, "right"), search=(0.01, 100.0), log=True
    )
    n_clusters: int = hyper(
        16,
        "clusters of phi (k-means)",
        interval=Interval(1, 10**4),
        kind=int,
        search=(2, 64),
        log=True,
    )
    collapser_samples: int = hyper(
        2000, "random-play states phi is fit on", interval=Interval(1, 10**6), kind=int
    )
    uniform_mix: float = hyper(
        0.0, "uniform share of the exploration draw", interval=Interval(0, 1), search=(0.0, 1.0)
    )
    count: str = hyper("all", "which steps are counted", options=("all", "exploration"), kind=str)


class StateCollapser:
    """The state-collapsing function ``phi``: k-means on states gathered by a random policy.

    Features are standardized before clustering so that one wide feature (Blackjack's player sum)
    does not drown the others (its usable-ace flag). ``predict`` maps a state to its nearest
    centre. With ``identity=True`` the state index of a tabular featurizer is its own cluster.
    """

    def __init__(self, n_clusters: int = 16, identity: bool = False, n_init: int = 3) -> None:
        if n_clusters < 1:
            raise ConfigError(f"n_clusters must be >= 1, got {n_clusters}")
        self.n_clusters = int(n_clusters)
        self.identity = bool(identity)
        self.n_init = int(n_init)

    def fit(self, X: np.ndarray, rng: np.random.Generator) -> StateCollapser:
        """Fit the k-means centres on the sample ``X`` of shape ``(n, d)``."""
        if self.identity:
            self.n_clusters_ = self.n_clusters
            return self
        from sklearn.cluster import KMeans
        from threadpoolctl import threadpool_limits

        X = np.asarray(X, dtype=np.float64)
        self.mean_ = X.mean(axis=0)
        scale = X.std(axis=0)
        self.scale_ = np.where(scale > 0, scale, 1.0)
        Z = (X - self.mean_) / self.scale_
        n_distinct = len(np.unique(Z, axis=0))
        k = max(1, min(self.n_clusters, n_distinct))
        seed = int(rng.integers(2**31 - 1))
        # One thread: OpenMP's start-up and spinning cost far more than this small fit (measured
        # 1-4 s with the default pool on a busy 2-core machine, 0.05 s with one thread), and
        # experiment workers already use every core.
        with threadpool_limits(1):
            kmeans = KMeans(n_clusters=k, n_init=self.n_init, random_state=seed).fit(Z)
        self.centers_ = np.ascontiguousarray(kmeans.cluster_centers_)
        self.n_clusters_ = k
        return self

    def predict(self, x: np.ndarray) -> int:
        """The cluster index of one state's feature vector."""
        if self.identity:
            return int(x[0])
        z = (x - self.mean_) / self.scale_
        return int(np.argmin(((self.centers_ - z) ** 2).sum(axis=1)))

    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        arrays = {
            f"{prefix}n_clusters": np.array(self.n_clusters_),
            f"{prefix}identity": np.array(self.identity),
        }
        if not self.identity:
            arrays |= {
                f"{prefix}centers": self.centers_,
                f"{prefix}mean": self.mean_,
                f"{prefix}scale": self.scale_,
            }
        return arrays

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], prefix: str = "") -> StateCollapser:
        collapser = cls(int(arrays[f"{prefix}n_clusters"]), bool(arrays[f"{prefix}identity"]))
        collapser.n_clusters_ = collapser.n_clusters
        if not collapser.identity:
            collapser.centers_ = np.ascontiguousarray(arrays[f"{prefix}centers"], dtype=np.float64)
            collapser.mean_ = np.asarray(arrays[f"{prefix}mean"], dtype=np.float64)
            collapser.scale_ = np.asarray(arrays[f"{prefix}scale"], dtype=np.float64)
        return collapser


class EpsilonUniform(Explorer):
    """With probability ``epsilon_t`` a uniformly random action, else the greedy one."""

    Params = EpsilonParams

    def __init__(self, n_actions: int, epsilon: HarmonicSchedule) -> None:
        if n_actions < 1:
            raise ConfigError(f"n_actions must be >= 1, got {n_actions}")
        self.n_actions = int(n_actions)
        self.epsilon = epsilon

    @classmethod
    def from_params(cls, params: EpsilonParams, context: BuildContext) -> EpsilonUniform:
        """The registry's builder."""
        return cls(context.n_actions, params.epsilon())

    def scalars(self, t: int) -> dict[str, float]:
        """The exploration rate of episode ``t``."""
        return {"epsilon": self.epsilon(t)}

    def choose(self, x: np.ndarray, q_row: np.ndarray, t: int, rng: np.random.Generator) -> int:
        if rng.random() < self.epsilon(t):
            return int(rng.integers(self.n_actions))
        return greedy_action(q_row, rng)

    def sample(self, x: np.ndarray, q_row: np.ndarray, t: int, rng: np.random.Generator) -> int:
        """:meth:`choose` (which learns nothing here)."""
        return self.choose(x, q_row, t, rng)


class IAUU(Explorer):
    """IAUU exploration: Gibbs sampling over per-cluster action counts ``M(c, a)``.

    Parameters
    ----------
    n_actions, epsilon:
        As for :class:`EpsilonUniform`.
    collapser:
        A fitted :class:`StateCollapser` (``phi``).
    rho:
        The temperature ``rho > 0``; larger values favour the least-taken action more sharply.
    uniform_mix:
        Mix this much of the uniform distribution into the exploration distribution (one of the
        paper's two ways to keep tabular Q-learning's convergence guarantee).
    count:
        ``"all"`` counts every action taken (the paper's main description); ``"exploration"`` counts
        only exploration steps (the paper's other convergence-preserving option).
    """

    Params = IAUUParams

    def __init__(
        self,
        n_actions: int,
        epsilon: HarmonicSchedule,
        collapser: StateCollapser,
        rho: float = 1.0,
        uniform_mix: float = 0.0,
        count: str = "all",
    ) -> None:
        if n_actions < 1:
            raise ConfigError(f"n_actions must be >= 1, got {n_actions}")
        if not rho > 0:
            raise ConfigError(f"IAUU temperature rho must be > 0, got {rho}")
        if not 0.0 <= uniform_mix <= 1.0:
            raise ConfigError(f"uniform_mix must be in [0, 1], got {uniform_mix}")
        if count not in ("all", "exploration"):
            raise ConfigError(f"count must be 'all' or 'exploration', got {count!r}")
        if not hasattr(collapser, "n_clusters_"):
            raise ConfigError("IAUU needs a fitted StateCollapser (call collapser.fit first)")
        self.n_actions = int(n_actions)
        self.epsilon = epsilon
        self.collapser = collapser
        self.rho = float(rho)
        self.uniform_mix = float(uniform_mix)
        self.count = count
        self.counts_ = np.zeros((collapser.n_clusters_, self.n_actions))

    @classmethod
    def from_params(cls, params: IAUUParams, context: BuildContext) -> IAUU:
        """Build IAUU for ``context`` (the registry's builder).

        ``phi`` is the identity for tabular states, else k-means on random-play states (fit now,
        or restored from the saved arrays).
        """
        if context.tabular:
            collapser = StateCollapser(int(context.featurizer.n_states), identity=True)
            collapser.fit(np.empty((0, 1)), np.random.default_rng(0))
        elif context.extras.get("collapser") is not None:  # the task's shared one
            collapser = context.extras["collapser"]
        elif context.fit:
            seq = context.seed_sequence(COLLAPSER_SEED_KEY)
            states = random_states(context.env, context.featurizer, params.collapser_samples, seq)
            collapser = StateCollapser(params.n_clusters)
            collapser.fit(states, np.random.default_rng(seq.spawn(1)[0]))
        else:  # restored: load_arrays puts the saved phi and counts in place
            collapser = StateCollapser(params.n_clusters)
            collapser.n_clusters_ = params.n_clusters
        return cls(
            context.n_actions,
            params.epsilon(),
            collapser,
            params.rho,
            params.uniform_mix,
            params.count,
        )

    def probabilities(self, cluster: int) -> np.ndarray:
        """The exploration distribution ``p(a | s)`` for a state in ``cluster``."""
        p = gibbs_probabilities(self.counts_[cluster], self.rho)
        if self.uniform_mix:
            p = (1.0 - self.uniform_mix) * p + self.uniform_mix / self.n_actions
        return p

    def scalars(self, t: int) -> dict[str, float]:
        """The exploration rate of episode ``t``."""
        return {"epsilon": self.epsilon(t)}

    def choose(self, x: np.ndarray, q_row: np.ndarray, t: int, rng: np.random.Generator) -> int:
        # Counting happens here rather than in a separate observe() since phi(s) is already known.
        cluster, action, explored = self._draw(x, q_row, t, rng)
        if explored or self.count == "all":
            self.counts_[cluster, action] += 1.0
        return action

    def sample(self, x: np.ndarray, q_row: np.ndarray, t: int, rng: np.random.Generator) -> int:
        """:meth:`choose`'s draw, the counts left as they were."""
        return self._draw(x, q_row, t, rng)[1]

    def _draw(
        self, x: np.ndarray, q_row: np.ndarray, t: int, rng: np.random.Generator
    ) -> tuple[int, int, bool]:
        """``(cluster, action, explored)``: one epsilon step's draw, nothing counted."""
        cluster = self.collapser.predict(x)
        if rng.random() < self.epsilon(t):
            p = self.probabilities(cluster)
            action = int(np.searchsorted(np.cumsum(p), rng.random() * p.sum(), side="right"))
            return cluster, min(action, self.n_actions - 1), True
        return cluster, greedy_action(q_row, rng), False

    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        return {f"{prefix}counts": self.counts_} | self.collapser.to_arrays(f"{prefix}phi_")

    def load_arrays(self, arrays: dict[str, np.ndarray], prefix: str = "") -> None:
        collapser = StateCollapser.from_arrays(arrays, f"{prefix}phi_")
        counts = np.asarray(arrays[f"{prefix}counts"], dtype=np.float64)
        expected = (collapser.n_clusters_, self.n_actions)
        if counts.shape != expected:
            raise ConfigError(f"IAUU counts have shape {counts.shape}, expected {expected}")
        self.collapser = collapser
        self.counts_ = counts.copy()
