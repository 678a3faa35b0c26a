"""Block types of the voxel world and their physical properties.

The world is a ``uint8`` array ``blocks[x, y, z]``: ``x`` grows eastward, ``y`` northward and
``z`` upward. Block ``(i, j, k)`` fills the unit cube ``[i, i+1) x [j, j+1) x [k, k+1)``.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class Block(IntEnum):
    """The block ids of the voxel world."""

    AIR = 0
    GRASS = 1
    DIRT = 2
    STONE = 3
    SAND = 4
    GRAVEL = 5
    WATER = 6
    LOG = 7
    LEAVES = 8
    SNOW = 9
    BEDROCK = 10
    WOOL_BLUE = 11
    WOOL_RED = 12
    WOOL_YELLOW = 13
    WOOL_WHITE = 14
    PLANKS = 15
    COBBLESTONE = 16


N_BLOCK_TYPES = len(Block)

# SOLID: blocks the agent's movement and counts as occupied in the occupancy grid.
SOLID = np.ones(N_BLOCK_TYPES, dtype=np.bool_)
SOLID[Block.AIR] = False
SOLID[Block.WATER] = False

# OCCUPIED: what the paper's occupancy grid marks with 1: "solid (dirt, grass, ...) or water".
OCCUPIED = SOLID.copy()
OCCUPIED[Block.WATER] = True

# OPAQUE: a ray stops at the block (water and leaves are drawn but let some light through).
OPAQUE = SOLID.copy()
OPAQUE[Block.LEAVES] = False

LIQUID = np.zeros(N_BLOCK_TYPES, dtype=np.bool_)
LIQUID[Block.WATER] = True

# Base colours (RGB) from which the procedural textures are built.
BASE_COLOR = np.array(
    [
        (0, 0, 0),  # air (unused)
        (95, 159, 53),  # grass
        (134, 96, 67),  # dirt
        (125, 125, 125),  # stone
        (219, 207, 163),  # sand
        (136, 126, 126),  # gravel
        (47, 67, 244),  # water
        (102, 81, 51),  # log
        (58, 122, 36),  # leaves
        (240, 251, 251),  # snow
        (50, 50, 50),  # bedrock
        (53, 57, 157),  # blue wool
        (161, 39, 35),  # red wool
        (249, 198, 40),  # yellow wool
        (234, 236, 237),  # white wool
        (162, 130, 78),  # planks
        (122, 122, 122),  # cobblestone
    ],
    dtype=np.uint8,
)
assert len(BASE_COLOR) == N_BLOCK_TYPES
