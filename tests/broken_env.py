"""A test env that breaks at run time (its third step raises): ``broken_env:Broken-v0``.

Specs name it by Gymnasium's ``module:id`` form, so experiment workers import and register it
themselves: it stands for a bug that no up-front check can see.
"""

from __future__ import annotations

import gymnasium as gym

from geql.envs.chain import NChainEnv


class BrokenChainEnv(NChainEnv):
    """The n-Chain, except that every episode's third step raises."""

    def reset(self, *, seed=None, options=None):  # noqa: ANN001, ANN201 - Gymnasium's signature
        self.steps = 0
        return super().reset(seed=seed, options=options)

    def step(self, action: int):  # noqa: ANN201
        self.steps += 1
        if self.steps == 3:
            raise RuntimeError("the test env broke at its third step")
        return super().step(action)


if "Broken-v0" not in gym.registry:
    gym.register("Broken-v0", entry_point=BrokenChainEnv, max_episode_steps=50)
