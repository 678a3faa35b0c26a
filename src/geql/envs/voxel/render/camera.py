"""The first-person camera of the voxel world and the ``render()`` of the task envs.

The :class:`Camera` builds the renderer only when the first frame is asked for, so the world,
physics and occupancy grid work (and are tested) without compiling it.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from geql.envs.voxel.render.renderer import Renderer
from geql.envs.voxel.render.skylight import SkyLight
from geql.envs.voxel.sim.weather import Weather
from geql.envs.voxel.sim.world import World
from geql.errors import ConfigError


def sky_light(weather: Weather) -> SkyLight:
    """The renderer's frozen ``SkyLight`` for the world's current time of day and weather."""
    return SkyLight(
        time_of_day=weather.time_of_day,
        fog=weather.fog,
        rain=weather.rain,
        clouds=True,
        cloud_offset=weather.cloud_offset,
    )


def observation_space(width: int, height: int) -> spaces.Dict:
    """``Dict(rgb=Box(0, 255, (height, width, 3), uint8), occupancy=MultiBinary(36))``."""
    return spaces.Dict(
        {
            "rgb": spaces.Box(0, 255, (int(height), int(width), 3), dtype=np.uint8),
            "occupancy": spaces.MultiBinary(36),
        }
    )


class Camera:
    """First-person view of a world; the renderer is created on the first frame.

    Parameters
    ----------
    width, height : frame size in pixels (the paper uses 320 x 240).
    pitch : view pitch in radians (negative looks down).
    draw_arm : draw the agent's arm in the lower right corner.
    view_distance : how far rays travel before the sky.
    """

    def __init__(
        self,
        width: int = 320,
        height: int = 240,
        pitch: float = 0.0,
        draw_arm: bool = False,
        view_distance: float = 96.0,
    ) -> None:
        if int(width) < 8 or int(height) < 8:
            raise ConfigError(f"frame size must be at least 8 x 8, got {width} x {height}")
        self.width = int(width)
        self.height = int(height)
        self.pitch = float(pitch)
        self.draw_arm = bool(draw_arm)
        self.view_distance = float(view_distance)
        self._renderer = None
        self._frame = np.zeros((self.height, self.width, 3), dtype=np.uint8)

    @property
    def renderer(self):
        if self._renderer is None:
            self._renderer = Renderer(
                width=self.width,
                height=self.height,
                view_distance=self.view_distance,
                draw_arm=self.draw_arm,
            )
        return self._renderer

    def frame(self, world: World) -> np.ndarray:
        """A fresh ``(height, width, 3)`` uint8 image of what the agent sees."""
        image = self.renderer.render(
            world.blocks,
            world.agent.eye(),
            world.agent.yaw(),
            self.pitch,
            sky=sky_light(world.sky),
            creatures=world.creature_boxes(),
            out=self._frame,
        )
        # The buffer is reused between frames; observations must not change under the caller.
        return image.copy()

    def observe(self, world: World) -> dict[str, np.ndarray]:
        """The observation dict of :func:`observation_space`."""
        return {"rgb": self.frame(world), "occupancy": world.occupancy()}


class FirstPersonRender:
    """``render()`` for the voxel task envs: the agent's current frame in ``rgb_array`` mode.

    Mixed into envs that keep ``render_mode``, ``camera``, ``world`` and the last observation
    ``_obs`` (``None`` before the first reset).
    """

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        if self._obs is None:
            return self.camera.frame(self.world)
        return self._obs["rgb"].copy()
