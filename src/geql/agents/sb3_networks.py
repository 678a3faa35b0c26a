"""The torch side of geql's SB3 agents: MinAtar's published network and its DQN schedule.

This module imports torch and Stable-Baselines3 at its top, so :mod:`geql.agents.sb3` imports it
inside its functions only, once it has checked that the ``compare`` extra is installed.

What it reproduces is MinAtar's own DQN (Young and Tian 2019; ``examples/dqn.py`` in
github.com/kenjyoung/MinAtar, the code that ran the published results): a Q-network of one
convolution of 16 3 x 3 filters at stride 1 over the ``C x 10 x 10`` frame, a hidden layer of 128
rectified units and a linear output per action, and epsilon falling linearly from 1 over a
fixed number of frames after a warm-up of uniformly random play. The classes are rebuilt from
geql's validated config whenever a model is made or loaded (:mod:`geql.agents.sb3`), never
unpickled from a model file (docs/security.md).
"""

from __future__ import annotations

from typing import Any

import torch
from gymnasium import spaces
from stable_baselines3 import DQN
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

# MinAtar's convolution: 16 filters (a quarter of the Nature DQN's 64), 3 x 3, stride 1, no
# padding, so a 10 x 10 frame gives 8 x 8 maps.
FILTERS = 16
KERNEL = 3

# MinAtar's centred RMSProp (its GRAD_MOMENTUM, SQUARED_GRAD_MOMENTUM and MIN_SQUARED_GRAD); the
# step size is the agent's dqn_learning_rate.
RMSPROP_KWARGS: dict[str, Any] = {"alpha": 0.95, "eps": 0.01, "momentum": 0.95, "centered": True}


def conv_output_size(side: int) -> int:
    """The side of the maps a ``KERNEL`` x ``KERNEL`` convolution at stride 1 leaves of ``side``."""
    return side - KERNEL + 1


class MinAtarConv(BaseFeaturesExtractor):
    """MinAtar's DQN torso: the 3 x 3 convolution, rectified, flattened.

    It reads the frame channels first, as floats (SB3 turns the stored ``uint8`` 0/1 cells into
    floats before the network, as MinAtar's ``get_state`` does). SB3's Q-network puts the
    hidden layer (``net_arch``) and the output layer after it.
    """

    def __init__(self, observation_space: spaces.Box) -> None:
        channels, height, width = observation_space.shape
        features = FILTERS * conv_output_size(height) * conv_output_size(width)
        super().__init__(observation_space, features_dim=features)
        self.conv = torch.nn.Conv2d(channels, FILTERS, kernel_size=KERNEL, stride=1)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        """The rectified feature maps of a batch of frames, one row per frame."""
        return torch.flatten(torch.relu(self.conv(observations)), start_dim=1)


def minatar_epsilon(frame: int, warmup: int, frames: int, start: float, end: float) -> float:
    """MinAtar's exploration rate at ``frame``: ``start`` until ``warmup``, then linear to ``end``.

    It reaches ``end`` ``frames`` frames after the warm-up and stays there (MinAtar's
    ``world_dynamics``: 1 to 0.1 over the 100,000 frames after the 5,000 of random play).
    """
    since = max(frame - warmup, 0)
    if since >= frames:
        return end
    return start + (end - start) * since / frames


class StepScheduledDQN(DQN):
    """SB3's DQN with epsilon on a fixed count of env steps, not a share of the budget.

    SB3's own schedule spreads epsilon's fall over ``exploration_fraction`` of the steps that
    ``learn`` is given, so the exploration of a run would hang on its budget; MinAtar's falls
    over a fixed ``exploration_steps`` frames after the warm-up (``learning_starts``), whatever
    the budget, and this class does the same (:func:`minatar_epsilon`). Everything else is
    SB3's DQN. ``exploration_steps`` is a plain integer, stored as JSON in SB3's zip.
    """

    exploration_steps: int = 0

    def _on_step(self) -> None:
        super()._on_step()
        self.exploration_rate = minatar_epsilon(
            self.num_timesteps,
            self.learning_starts,
            self.exploration_steps,
            self.exploration_initial_eps,
            self.exploration_final_eps,
        )
