"""Test envs, registered on import: a spec names them by id (``Broken-v0``) once a test has
imported this module, and experiment workers get the run's registration with their jobs (a spec
never names a module, ``fixture_envs:Broken-v0``, for Gymnasium to import).

- ``Broken-v0``: the n-Chain whose every episode's third step raises, a bug no up-front check
  can see;
- ``Counting-v0``: the n-Chain that reports its state in ``info["state"]`` and declares it a
  per-step value worth keeping (``metadata["step_info"]``).
"""

from __future__ import annotations

import gymnasium as gym

from geql.envs.capabilities import STEP_INFO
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


class CountingChainEnv(NChainEnv):
    """The n-Chain with its state in every step's info, declared as a per-step value."""

    metadata = {**NChainEnv.metadata, STEP_INFO: ("state",)}

    def reset(self, *, seed=None, options=None):  # noqa: ANN001, ANN201 - Gymnasium's signature
        obs, info = super().reset(seed=seed, options=options)
        return obs, {**info, "state": obs}

    def step(self, action: int):  # noqa: ANN201
        obs, reward, terminated, truncated, info = super().step(action)
        return obs, reward, terminated, truncated, {**info, "state": obs}


if "Counting-v0" not in gym.registry:
    gym.register("Counting-v0", entry_point=CountingChainEnv, max_episode_steps=12)
