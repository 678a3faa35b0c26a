"""The uniform random policy as an agent: the floor every learner is read against.

``make_agent(env, "random", seed=...)`` (``geql train ENV -a random``) builds an agent with the
same interface as every other: ``learn`` plays episodes, each action drawn uniformly from the
env's actions, and records them in ``history_`` (returns, lengths, wall and CPU times, the env's
declared extras) as any agent's learning run does, so a spec's store, report and statistics take
random play beside the learners with no special case. It learns nothing and takes no
hyperparameters.

Its value of every action is 0, so every action ties. ``predict(obs)`` (``deterministic=True``)
is then, as for every geql agent whose values tie, an action drawn uniformly at random from the
greedy policy's tie-breaking stream (:meth:`geql.Agent.greedy_action`): the random policy's
greedy evaluation is random play, which is what a baseline row in a table should measure.
There is no deterministic random policy (always action 0 is a policy of its own, and on a
sparse-reward task often a worse one). ``predict(obs, deterministic=False)`` draws uniformly
too, from the sampling stream. Stable-Baselines3 has no such agent; its ``env.action_space
.sample()`` is the nearest thing, with the env's own random stream instead of the agent's seed.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from geql.agents.base import Agent
from geql.registry import BuildContext


class RandomAgent(Agent):
    """Uniformly random actions: learns nothing, saves nothing but its config and episode count."""

    @classmethod
    def from_params(cls, params: None, context: BuildContext) -> RandomAgent:
        """The registry's builder (the agent takes no parameters)."""
        return cls(context.env, context.featurizer, context.config, context.seed)

    @property
    def n_actions(self) -> int:
        """The number of actions, ``0 .. n - 1``."""
        return int(self.env.action_space.n)

    def _run_episode(self, t: int) -> tuple[float, int, dict[str, Any]]:
        """One episode of uniformly random actions, drawn from the agent's own stream."""
        _, info = self._reset_features(t)
        total, length, terminated, truncated = 0.0, 0, False, False
        limit = self._step_limit
        while not (terminated or truncated):
            action = int(self.rng.integers(self.n_actions))
            _, reward, terminated, truncated, info = self._step_features(action, t, length + 1)
            total += float(reward)
            length += 1
            if limit is not None and length >= limit:
                truncated = True  # the step budget's last episode is cut (see Agent.learn)
        return total, length, info

    def _action_values(self, obs: Any) -> np.ndarray:
        """0 for every action: they all tie."""
        return np.zeros(self.n_actions)

    def _behaviour_action(self, obs: Any) -> int:
        """A uniformly random action, from the sampling stream (nothing learned changes)."""
        return int(self._sampling_rng.integers(self.n_actions))

    def _state_arrays(self) -> dict[str, np.ndarray]:
        return {}

    def _load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Nothing to restore: the model file's config and episode count are the whole agent."""
