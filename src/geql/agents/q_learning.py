"""Q-learning with any approximator and any explorer: the loop of Algorithm 1 (GEQL).

With the ``booster`` approximator and IAUU exploration this is GEQL itself; with the other
approximators and explorers it is each of the paper's baselines, run by the same loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from geql.agents.base import Agent
from geql.approximators.base import QFunction
from geql.config import Interval, hyper
from geql.exploration import Explorer
from geql.featurizers import Featurizer
from geql.registry import BuildContext
from geql.transitions import Transitions

# An info key an env sets on a step whose action had no effect; that transition is not learned.
ACTION_IGNORED = "action_ignored"


@dataclass(frozen=True)
class QLearningParams:
    """What the Q-learning loop itself takes (the approximator and explorer take the rest)."""

    gamma: float = hyper(0.95, "discount of the TD targets", interval=Interval(0, 1, "left"))
    segment_steps: int = hyper(
        1_000,
        "an episode longer than this is learned in segments: Q is updated after every this many "
        "of its steps, not only at its end (0: at its end only)",
        interval=Interval(0, 10**9),
        kind=int,
    )


class QLearningAgent(Agent):
    """Algorithm 1: act with ``Q`` and the explorer for an episode, then update ``Q`` once.

    An episode longer than ``segment_steps`` (an env without a time limit whose policy does not
    reach the goal yet) updates ``Q`` after every ``segment_steps`` of its steps as well, so it
    learns, and holds at most that many transitions in memory, before it ends. The approximator
    takes each segment as it takes an episode's batch (the batch learners count it towards
    ``retrain_every``). Every episode of the paper's tasks is far shorter, so there this is
    Algorithm 1's one update per episode.
    """

    Params = QLearningParams

    def __init__(
        self,
        env: gym.Env,
        q_function: QFunction,
        explorer: Explorer,
        featurizer: Featurizer,
        config: dict[str, Any],
        seed: int | np.random.SeedSequence | None = None,
        segment_steps: int = 1_000,
    ) -> None:
        super().__init__(env, featurizer, config, seed)
        self.q_function = q_function
        self.explorer = explorer
        self.segment_steps = int(segment_steps)

    @classmethod
    def from_params(cls, params: QLearningParams, context: BuildContext) -> QLearningAgent:
        """The registry's builder: the loop around ``context``'s approximator and explorer."""
        return cls(
            context.env,
            context.q_function,
            context.explorer,
            context.featurizer,
            context.config,
            context.seed,
            params.segment_steps,
        )

    def _plan(self, episodes: int) -> None:
        self.q_function.plan(episodes)

    def training_scalars(self, t: int) -> dict[str, float]:
        """The explorer's rate and the approximator's step size and size in episode ``t``."""
        return self.explorer.scalars(t) | self.q_function.scalars(t)

    def _run_episode(self, t: int) -> tuple[float, int, dict[str, Any]]:
        Q, featurize, rng = self.q_function, self.featurizer, self.rng
        X: list[np.ndarray] = []
        A: list[int] = []
        R: list[float] = []
        X2: list[np.ndarray] = []
        terminals: list[bool] = []
        obs, info = self._reset_env()  # line 3: s_1 is the start state
        x = featurize(obs)
        total, terminated, truncated = 0.0, False, False
        steps, limit, segment = 0, self._step_limit, self.segment_steps
        while not (terminated or truncated):  # line 4: for i = 1..E
            steps += 1
            action = self.explorer.choose(x, Q.values_row(x), t, rng)  # line 5: Q and IAUU
            obs, reward, terminated, truncated, info = self.env.step(action)  # line 6
            if limit is not None and steps >= limit:
                truncated = True  # the step budget's last episode is cut (see Agent.learn)
            x2 = featurize(obs)
            total += float(reward)
            if info.get(ACTION_IGNORED):
                # The env says the action changed nothing (a Blackjack natural): nothing to learn.
                x = x2
                continue
            Q.observe_step(x, action, float(reward), x2, terminated, t)  # the Q table learns here
            X.append(x)
            A.append(action)
            R.append(reward)
            X2.append(x2)
            terminals.append(terminated)
            x = x2
            if segment and len(A) >= segment and not (terminated or truncated):
                _update(Q, X, A, R, X2, terminals, t)  # a long episode learns as it goes
        _update(Q, X, A, R, X2, terminals, t)  # lines 7-8: fit h to Eq. 2's residuals, add it
        return total, steps, info

    def action_values(self, obs: Any) -> np.ndarray:
        return np.asarray(self.q_function.values_row(self.featurizer(obs)), dtype=np.float64)

    def _state_arrays(self) -> dict[str, np.ndarray]:
        return self.q_function.to_arrays("q_") | self.explorer.to_arrays("explorer_")

    def _load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        self.q_function.load_arrays(arrays, "q_")
        self.explorer.load_arrays(arrays, "explorer_")


def _update(
    Q: QFunction,
    X: list[np.ndarray],
    A: list[int],
    R: list[float],
    X2: list[np.ndarray],
    terminals: list[bool],
    t: int,
) -> None:
    """Update ``Q`` on the transitions gathered (Q <- Q + alpha_t h), then forget them."""
    if not A:
        return
    batch = Transitions(
        X=np.asarray(X, dtype=np.float64),
        A=np.asarray(A, dtype=np.int64),
        R=np.asarray(R, dtype=np.float64),
        X2=np.asarray(X2, dtype=np.float64),
        terminated=np.asarray(terminals, dtype=np.bool_),
    )
    Q.update(batch, t)
    for gathered in (X, A, R, X2, terminals):
        gathered.clear()
