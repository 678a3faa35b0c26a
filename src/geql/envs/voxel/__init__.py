"""A small headless Minecraft-like voxel world, in two layers.

- :mod:`geql.envs.voxel.sim`: the simulation (blocks, terrain, physics, creatures, weather,
  occupancy, the world's state);
- :mod:`geql.envs.voxel.render`: what the agent sees (the camera, the column renderer and the
  per-pixel ray caster, layers, screen views, sky light, textures, top-down maps).

The simulation never imports the renderer, and nothing here compiles the numba renderer until a
frame is drawn, so the world, physics and occupancy grid work without it.
"""

from geql.envs.voxel.render.camera import Camera
from geql.envs.voxel.render.mapview import top_down_map
from geql.envs.voxel.sim.blocks import Block
from geql.envs.voxel.sim.creatures import Herd
from geql.envs.voxel.sim.occupancy import occupancy_grid
from geql.envs.voxel.sim.physics import ACTION_NAMES, step_agent
from geql.envs.voxel.sim.terrain import generate_blocks, generate_terrain
from geql.envs.voxel.sim.weather import Weather
from geql.envs.voxel.sim.world import Pose, World

__all__ = [
    "ACTION_NAMES",
    "Block",
    "Camera",
    "Herd",
    "Pose",
    "Weather",
    "World",
    "generate_blocks",
    "generate_terrain",
    "occupancy_grid",
    "step_agent",
    "top_down_map",
]
