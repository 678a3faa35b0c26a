"""The paper's 4 x 3 x 3 occupancy grid of the cells around the agent.

Cell ``(level, row, col)`` of the grid, flattened in that (C) order to a ``(36,)`` int8 vector:

* ``level`` 0..3 is the height ``z - 1 + level``: the block under the feet, feet, head, above head;
* ``row`` 0..2 runs ahead to behind (row 0 is one cell in the facing direction, row 1 is the
  agent's own column);
* ``col`` 0..2 runs left to right as seen by the agent.

So index ``9 * level + 3 * row + col``; the agent's feet cell is index 13, the cell straight
ahead at feet level is index 10. A cell is 1 if it holds a solid block or water
(``blocks.OCCUPIED``). Columns outside the world and cells below ``z = 0`` count as occupied,
like walls; cells above the top of the array are air.
"""

from __future__ import annotations

import numpy as np

from geql.envs.voxel.sim.blocks import OCCUPIED
from geql.envs.voxel.sim.physics import FACING_VECTORS

GRID_SHAPE = (4, 3, 3)
GRID_SIZE = 36


def grid_offsets(facing: int) -> tuple[np.ndarray, np.ndarray]:
    """World (dx, dy) of the 3 x 3 columns, indexed ``[row, col]``, for the given facing."""
    fx, fy = FACING_VECTORS[facing % 4]
    rx, ry = FACING_VECTORS[(facing + 1) % 4]  # the agent's right hand
    ahead = np.array([1, 0, -1])[:, None]
    right = np.array([-1, 0, 1])[None, :]
    return ahead * fx + right * rx, ahead * fy + right * ry


def occupancy_grid(blocks: np.ndarray, x: int, y: int, z: int, facing: int) -> np.ndarray:
    """The ``(36,)`` int8 occupancy vector of the agent at feet ``(x, y, z)`` facing ``facing``."""
    sx, sy, sz = blocks.shape
    dx, dy = grid_offsets(facing)
    cx, cy = x + dx, y + dy
    cz = z - 1 + np.arange(4)[:, None, None]
    inside = (cx >= 0) & (cx < sx) & (cy >= 0) & (cy < sy)
    cells = np.broadcast_to(inside, GRID_SHAPE)
    px = np.broadcast_to(np.clip(cx, 0, sx - 1), GRID_SHAPE)
    py = np.broadcast_to(np.clip(cy, 0, sy - 1), GRID_SHAPE)
    pz = np.broadcast_to(np.clip(cz, 0, sz - 1), GRID_SHAPE)
    occupied = OCCUPIED[blocks[px, py, pz]]
    occupied = np.where(cz >= sz, False, occupied)
    occupied = np.where(cells, occupied, True)
    occupied = np.where(cz < 0, True, occupied)
    return occupied.astype(np.int8).reshape(GRID_SIZE)
