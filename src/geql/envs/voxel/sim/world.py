"""The voxel world's state: blocks, the agent's pose, animals and weather.

A :class:`World` is plain state plus a few helpers; movement rules live in
:mod:`~geql.envs.voxel.sim.physics`, animals in :mod:`~geql.envs.voxel.sim.creatures`, the time
of day and weather in :mod:`~geql.envs.voxel.sim.weather`. What the agent sees is drawn by
:mod:`geql.envs.voxel.render` (the camera in :mod:`~geql.envs.voxel.render.camera`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from geql.envs.voxel.sim.creatures import Herd
from geql.envs.voxel.sim.occupancy import occupancy_grid
from geql.envs.voxel.sim.physics import settle, step_agent
from geql.envs.voxel.sim.weather import Weather
from geql.errors import ConfigError

EYE_HEIGHT = 1.6


@dataclass
class Pose:
    """The agent's pose: column ``(x, y)``, feet height ``z`` and facing 0..3 (N, E, S, W)."""

    x: int
    y: int
    z: int
    facing: int = 0

    @property
    def position(self) -> tuple[int, int, int]:
        return (self.x, self.y, self.z)

    def eye(self) -> np.ndarray:
        """Eye point ``(x + 0.5, y + 0.5, z + 1.6)``."""
        return np.array([self.x + 0.5, self.y + 0.5, self.z + EYE_HEIGHT], dtype=np.float64)

    def yaw(self) -> float:
        """Yaw in radians: 0 looks along +y (north), pi/2 along +x (east)."""
        return self.facing * math.pi / 2.0


class World:
    """Blocks, sea level, the agent, animals and sky.

    Parameters
    ----------
    blocks : uint8 array ``(sx, sy, sz)`` of block ids.
    sea_level : height of the sea surface (water fills cells with ``z < sea_level``).
    agent : starting pose (default: dropped into the middle column).
    herd : animals, or None for none.
    sky : clock and weather (default: a still, clear noon).
    max_step : highest ledge jump + forward can climb.
    """

    def __init__(
        self,
        blocks: np.ndarray,
        sea_level: int,
        agent: Pose | None = None,
        herd: Herd | None = None,
        sky: Weather | None = None,
        max_step: int = 1,
    ) -> None:
        blocks = np.asarray(blocks)
        if blocks.ndim != 3 or blocks.dtype != np.uint8:
            raise ConfigError(
                f"blocks must be a 3-D uint8 array, got {blocks.dtype} {blocks.shape}"
            )
        if int(max_step) < 0:
            raise ConfigError(f"max_step must be >= 0, got {max_step}")
        self.blocks = blocks
        self.sea_level = int(sea_level)
        self.max_step = int(max_step)
        if agent is None:
            x, y = blocks.shape[0] // 2, blocks.shape[1] // 2
            agent = Pose(x, y, settle(blocks, x, y, blocks.shape[2]))
        self.agent = agent
        self.herd = herd
        self.sky = sky if sky is not None else Weather(day_night=False, weather=False)
        self.steps = 0

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(self.blocks.shape)

    @property
    def elevation(self) -> int:
        """The agent's feet height above the sea surface (-1 while swimming)."""
        return self.agent.z - self.sea_level

    def act(self, action: int) -> None:
        """Move the agent by one physics action (see :func:`physics.step_agent`)."""
        a = self.agent
        a.x, a.y, a.z, a.facing = step_agent(
            self.blocks, a.x, a.y, a.z, a.facing, action, self.max_step
        )

    def step_time(self) -> None:
        """Advance the sky (clock, clouds, weather) by one step."""
        self.sky.step()

    def tick(self) -> None:
        """Everything but the agent moves on by one step: sky and animals."""
        self.step_time()
        if self.herd is not None:
            self.herd.step(self.blocks, (self.agent.x, self.agent.y))
        self.steps += 1

    def occupancy(self) -> np.ndarray:
        """The agent's ``(36,)`` int8 occupancy grid (see :mod:`occupancy`)."""
        a = self.agent
        return occupancy_grid(self.blocks, a.x, a.y, a.z, a.facing)

    def creature_boxes(self) -> np.ndarray | None:
        """The animals as the renderer's ``(n, 9)`` boxes, or None without animals."""
        if self.herd is None or len(self.herd) == 0:
            return None
        return self.herd.boxes()

    def info(self) -> dict:
        """The ``info`` entries every voxel env reports."""
        return {
            "position": self.agent.position,
            "facing": self.agent.facing,
            "elevation": self.elevation,
            "sea_level": self.sea_level,
            "time_of_day": self.sky.time_of_day,
        }
