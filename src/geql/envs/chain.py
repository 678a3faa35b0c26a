"""The n-Chain of Strens (2000), "A Bayesian framework for reinforcement learning".

See :class:`NChainEnv` for the dynamics, spaces and rewards.
"""

from __future__ import annotations

import math
from numbers import Integral, Real
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from geql.envs.capabilities import KnownModel
from geql.errors import ConfigError

FORWARD = 0
RETURN = 1


class NChainEnv(gym.Env[int, int], KnownModel):
    """The n-Chain of Strens (2000), "A Bayesian framework for reinforcement learning".

    Description
    -----------
    A chain of ``n`` states 0..n-1. Moving forward pays nothing until the last state, where staying
    forward pays a large reward; returning to the start pays a small reward at once. The greedy
    agent keeps returning, so finding the large reward is an exploration problem.

    Model: :meth:`NChainEnv.transition_model` returns the exact dynamics ``(P, R)``, slip included,
    for model-based agents and tests.

    Action Space
    ------------
    ``Discrete(2)``: 0 = forward, 1 = return. With probability ``slip`` the *other* action's
    effect happens instead (one ``random()`` draw per step).

    Observation Space
    -----------------
    ``Discrete(n)``: the index of the current state (a plain ``int``).

    Rewards
    -------
    The effect that actually happens decides the reward: forward from state ``i < n-1`` moves to
    ``i+1`` and pays 0; forward in state ``n-1`` stays there and pays ``large``; return moves to
    state 0 and pays ``small``. The paper's phrase "zero reward in all states except transitions
    to state n-1" is read with Strens' and the old Gym ``NChain-v0`` rule that the large reward is
    paid for moving forward *from* the last state. Defaults follow the paper (``small=2``,
    ``large=100``, ``slip=0.2``, ``n=5``); the old Gym environment used ``large=10``.

    Starting State
    --------------
    State 0.

    Episode End
    -----------
    The task never terminates; ``geql/NChain-v0`` is registered with ``max_episode_steps=1000``,
    so episodes end by truncation (``truncated=True``), never ``terminated=True``.

    Arguments
    ---------
    n : int, default 5
        Number of states, at least 2.
    slip : float, default 0.2
        Probability in [0, 1] that the opposite action's effect happens.
    small : float, default 2.0
        Reward of the return effect.
    large : float, default 100.0
        Reward of the forward effect in the last state (old Gym used 10).
    render_mode : {None, "ansi"}, default None
        ``"ansi"`` makes :meth:`render` return the chain as text with the agent marked (as
        ``[i]``); ``None`` renders nothing.

    Version History
    ---------------
    v0: the first version in geql, registered as ``geql/NChain-v0``.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 4}

    def __init__(
        self,
        n: int = 5,
        slip: float = 0.2,
        small: float = 2.0,
        large: float = 100.0,
        render_mode: str | None = None,
    ) -> None:
        if isinstance(n, bool) or not isinstance(n, Integral) or n < 2:
            raise ConfigError(f"n (number of chain states) must be an integer >= 2, got {n!r}")
        if isinstance(slip, bool) or not isinstance(slip, Real) or not 0.0 <= float(slip) <= 1.0:
            raise ConfigError(f"slip must be a probability in [0, 1], got {slip!r}")
        for name, value in (("small", small), ("large", large)):
            if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value):
                raise ConfigError(f"{name} reward must be a finite number, got {value!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.n = int(n)
        self.slip = float(slip)
        self.small = float(small)
        self.large = float(large)
        self.render_mode = render_mode
        self.observation_space = spaces.Discrete(self.n)
        self.action_space = spaces.Discrete(2)
        self.state = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[int, dict[str, Any]]:
        """Put the agent in state 0."""
        super().reset(seed=seed)
        self.state = 0
        return 0, {}

    def step(self, action: int) -> tuple[int, float, bool, bool, dict[str, Any]]:
        """Apply forward (0) or return (1), slipping with probability ``slip``."""
        if action != FORWARD and action != RETURN:
            raise ValueError(f"action must be 0 (forward) or 1 (return), got {action!r}")
        # A slip swaps the effect: forward happens iff (chose forward) XOR (slipped).
        if (action == FORWARD) != (self.np_random.random() < self.slip):
            if self.state == self.n - 1:
                return self.state, self.large, False, False, {}
            self.state += 1
            return self.state, 0.0, False, False, {}
        self.state = 0
        return 0, self.small, False, False, {}

    def transition_model(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact dynamics with slip: ``P[s, a, s']`` probabilities and ``R[s, a]`` expected rewards.

        Returns fresh arrays of shapes ``(n, 2, n)`` and ``(n, 2)``.
        """
        n = self.n
        prob = np.zeros((n, 2, n))
        reward = np.zeros((n, 2))
        for s in range(n):
            forward_next = min(s + 1, n - 1)
            forward_reward = self.large if s == n - 1 else 0.0
            for a, p_forward in ((FORWARD, 1.0 - self.slip), (RETURN, self.slip)):
                prob[s, a, forward_next] += p_forward
                prob[s, a, 0] += 1.0 - p_forward
                reward[s, a] = p_forward * forward_reward + (1.0 - p_forward) * self.small
        return prob, reward

    def render(self) -> str | None:
        """Return the chain as text (agent as ``[i]``) in ``"ansi"`` mode, else ``None``."""
        if self.render_mode != "ansi":
            return None
        return " ".join(f"[{s}]" if s == self.state else f" {s} " for s in range(self.n))
