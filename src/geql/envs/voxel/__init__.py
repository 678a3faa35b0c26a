"""A small headless Minecraft-like voxel world: terrain, physics, animals, sky and rendering.

Nothing here imports the numba renderer until a frame is drawn, so the world, physics and
occupancy grid work without compiling it.
"""

from geql.envs.voxel.blocks import Block
from geql.envs.voxel.creatures import Herd
from geql.envs.voxel.mapview import top_down_map
from geql.envs.voxel.occupancy import occupancy_grid
from geql.envs.voxel.physics import ACTION_NAMES, step_agent
from geql.envs.voxel.terrain import generate_blocks, generate_terrain
from geql.envs.voxel.weather import Sky
from geql.envs.voxel.world import Agent, Camera, World

__all__ = [
    "ACTION_NAMES",
    "Agent",
    "Block",
    "Camera",
    "Herd",
    "Sky",
    "World",
    "generate_blocks",
    "generate_terrain",
    "occupancy_grid",
    "step_agent",
    "top_down_map",
]
