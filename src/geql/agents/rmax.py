"""RMax (Brafman and Tennenholtz 2003): model-based exploration, optimistic about the unknown.

A state-action pair is *known* once it has been tried ``m`` times; its model is then the
empirical reward and next-state distribution of those ``m`` tries. Unknown pairs are valued
optimistically at ``R_max / (1 - gamma)``. The agent acts greedily on the Q-values of the
resulting model, recomputed by value iteration each time a pair becomes known, so it is drawn to
try every pair ``m`` times before it settles. Needs discrete states (a tabular featurizer).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from geql.agents.base import Agent
from geql.config import Interval, hyper
from geql.envs.capabilities import KnownModel
from geql.errors import ConfigError
from geql.exploration import greedy_action
from geql.featurizers import Featurizer
from geql.registry import BuildContext


def value_iteration(
    rewards: np.ndarray,
    transitions: np.ndarray,
    known: np.ndarray,
    gamma: float,
    v_max: float,
    tol: float = 1e-8,
    max_iter: int = 10_000,
) -> np.ndarray:
    """Q of the RMax model: known pairs follow their empirical model, unknown ones get ``v_max``.

    ``rewards`` is ``(S, A)``, ``transitions`` ``(S, A, S + 1)`` where the last next-state is an
    absorbing terminal of value 0, ``known`` a boolean ``(S, A)`` mask.
    """
    n_states, n_actions = rewards.shape
    Q = np.full((n_states, n_actions), v_max)
    for _ in range(max_iter):
        V = np.append(Q.max(axis=1), 0.0)
        updated = np.where(known, rewards + gamma * transitions @ V, v_max)
        delta = np.abs(updated - Q).max()
        Q = updated
        if delta < tol * max(1.0, v_max):
            break
    return Q


@dataclass(frozen=True)
class RMaxParams:
    """RMax's hyperparameters."""

    gamma: float = hyper(0.95, "discount", interval=Interval(0, 1, "left"), search=(0.95, 0.999))
    rmax_m: int = hyper(5, "tries before a pair is known", interval=Interval(1, 10**6), kind=int)
    rmax_rmax: float | None = hyper(
        None,
        "the largest one-step reward (None: from the env's exact model)",
        interval=Interval(0, 1e12, "right"),
        nullable=True,
    )


class RMaxAgent(Agent):
    """RMax for environments with finitely many states and actions."""

    Params = RMaxParams

    def __init__(
        self,
        env: gym.Env,
        featurizer: Featurizer,
        config: dict[str, Any],
        seed: int | np.random.SeedSequence | None = None,
        m: int = 5,
        r_max: float = 1.0,
        gamma: float = 0.95,
    ) -> None:
        super().__init__(env, featurizer, config, seed)
        if featurizer.n_states is None:
            raise ConfigError("RMax needs discrete states (a tabular featurizer)")
        if m < 1:
            raise ConfigError(f"RMax known-ness threshold m must be >= 1, got {m}")
        if not 0.0 <= gamma < 1.0:
            raise ConfigError(f"gamma must be in [0, 1), got {gamma}")
        self.n_states = int(featurizer.n_states)
        self.n_actions = int(env.action_space.n)
        self.m = int(m)
        self.r_max = float(r_max)
        self.gamma = float(gamma)
        self.v_max = self.r_max / (1.0 - self.gamma)
        S, A = self.n_states, self.n_actions
        self.counts_ = np.zeros((S, A), dtype=np.int64)
        self.reward_sums_ = np.zeros((S, A))
        self.next_counts_ = np.zeros((S, A, S + 1))  # last column: episode terminated
        self.q_ = np.full((S, A), self.v_max)

    @classmethod
    def from_params(cls, params: RMaxParams, context: BuildContext) -> RMaxAgent:
        """Build RMax for ``context`` (the registry's builder).

        Without ``rmax_rmax``, R_max is read from the env's exact model (an env that offers one
        subclasses :class:`~geql.envs.capabilities.KnownModel`); when restoring, it comes from
        the saved arrays.
        """
        r_max = params.rmax_rmax
        if r_max is None and not context.fit:
            r_max = float(context.arrays["rmax_r_max"])
        if r_max is None and isinstance(context.env.unwrapped, KnownModel):
            r_max = float(np.max(context.env.unwrapped.transition_model()[1]))
        if r_max is None:
            raise ConfigError("rmax needs rmax_rmax (the largest one-step reward) for this env")
        return cls(
            context.env,
            context.featurizer,
            context.config,
            context.seed,
            m=params.rmax_m,
            r_max=r_max,
            gamma=params.gamma,
        )

    def _observe(self, s: int, a: int, reward: float, s2: int, terminated: bool) -> None:
        if self.counts_[s, a] >= self.m:
            return  # a known pair's model is fixed
        self.counts_[s, a] += 1
        self.reward_sums_[s, a] += reward
        self.next_counts_[s, a, self.n_states if terminated else s2] += 1
        if self.counts_[s, a] == self.m:
            self.plan()

    def plan(self) -> None:
        """Recompute ``Q`` from the current model by value iteration."""
        known = self.counts_ >= self.m
        n = np.maximum(self.counts_, 1)
        rewards = self.reward_sums_ / n
        transitions = self.next_counts_ / n[:, :, None]
        self.q_ = value_iteration(rewards, transitions, known, self.gamma, self.v_max)

    def training_scalars(self, t: int) -> dict[str, float]:
        """The share of state-action pairs known so far."""
        return {"known_pairs": float(np.mean(self.counts_ >= self.m))}

    def _run_episode(self, t: int) -> tuple[float, int, dict[str, Any]]:
        x, info = self._reset_features(t)
        s = int(x[0])
        total, length, terminated, truncated = 0.0, 0, False, False
        limit = self._step_limit
        while not (terminated or truncated):
            action = greedy_action(self.q_[s], self.rng)
            x2, reward, terminated, truncated, info = self._step_features(action, t, length + 1)
            if limit is not None and length + 1 >= limit:
                truncated = True  # the step budget's last episode is cut (see Agent.learn)
            s2 = int(x2[0])
            self._observe(s, action, float(reward), s2, terminated)
            total += float(reward)
            length += 1
            s = s2
        return total, length, info

    def _action_values(self, obs: Any) -> np.ndarray:
        return self.q_[int(self.featurizer(obs)[0])].copy()

    def _behaviour_action(self, obs: Any) -> int:
        """What RMax plays while learning: greedy on its optimistic Q, ties broken at random."""
        return greedy_action(self.q_[int(self.featurizer(obs)[0])], self._sampling_rng)

    def _state_arrays(self) -> dict[str, np.ndarray]:
        return {
            "rmax_counts": self.counts_,
            "rmax_reward_sums": self.reward_sums_,
            "rmax_next_counts": self.next_counts_,
            "rmax_r_max": np.array(self.r_max),
        }

    def _load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        loaded = {}
        for key, like in (
            ("rmax_counts", self.counts_),
            ("rmax_reward_sums", self.reward_sums_),
            ("rmax_next_counts", self.next_counts_),
        ):
            saved = np.asarray(arrays[key])
            if saved.shape != like.shape:
                raise ConfigError(f"saved {key} has shape {saved.shape}, expected {like.shape}")
            # Counts cast from floats (or from NaN) would be silently other counts.
            kind_ok = (
                saved.dtype.kind in "iu" if like.dtype.kind == "i" else saved.dtype.kind in "iuf"
            )
            if (
                not kind_ok
                or not np.all(np.isfinite(saved))
                or (key != "rmax_reward_sums" and np.any(saved < 0))
            ):
                raise ConfigError(f"saved {key} holds values that are not counts or finite sums")
            loaded[key] = saved.astype(like.dtype)
        self.counts_ = loaded["rmax_counts"]
        self.reward_sums_ = loaded["rmax_reward_sums"]
        self.next_counts_ = loaded["rmax_next_counts"]
        self.plan()
