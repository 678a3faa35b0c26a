"""Discrete Minecraft-like movement: pure functions of the block array and the agent's pose.

The agent occupies two cells of its column, ``(x, y, z)`` (feet) and ``(x, y, z + 1)`` (head), and
faces one of the four directions 0..3 = north (+y), east (+x), south (-y), west (-x).

Rules (one action = one call of :func:`step_agent`):

* **forward** moves one cell in the facing direction if neither the feet cell nor the head cell
  there is solid and the cell is inside the world; so any step up blocks plain walking.
* **jump + forward** climbs onto the lowest ledge of height ``h`` in ``0..max_step`` for which the
  two cells at ``z + h`` and ``z + h + 1`` ahead are free and the agent's own column has head room
  for the jump (cells ``z + 2 .. z + h + 1`` free). With nothing to climb it acts like forward.
* **jump** alone rises two units and lands where it started: the pose does not change.
* **turn left / turn right** rotate by 90 degrees in place.
* After every move the agent falls any height until it stands on a solid block, or until its
  feet are in water: water is swum at its surface, so falling into water stops in the top water
  block (the eye stays above the surface). In water, forward moves along the surface and
  jump + forward climbs out onto a bank one block up.

Outside the array: horizontally it is a wall (the world edge), below ``z = 0`` it is solid,
above the top it is air.
"""

from __future__ import annotations

import numpy as np

from geql.envs.voxel.sim.blocks import LIQUID, SOLID

# (dx, dy) of facing 0..3 = north, east, south, west; a tuple so it cannot be mutated.
FACING_VECTORS: tuple[tuple[int, int], ...] = ((0, 1), (1, 0), (0, -1), (-1, 0))

FORWARD, TURN_LEFT, TURN_RIGHT, JUMP, JUMP_FORWARD = range(5)
ACTION_NAMES: tuple[str, ...] = ("forward", "turn_left", "turn_right", "jump", "jump_forward")


def in_columns(blocks: np.ndarray, x: int, y: int) -> bool:
    """Whether column ``(x, y)`` is inside the world."""
    return 0 <= x < blocks.shape[0] and 0 <= y < blocks.shape[1]


def is_solid(blocks: np.ndarray, x: int, y: int, z: int) -> bool:
    """Whether cell ``(x, y, z)`` blocks movement (the world edge and the floor below do)."""
    if not in_columns(blocks, x, y) or z < 0:
        return True
    if z >= blocks.shape[2]:
        return False
    return bool(SOLID[blocks[x, y, z]])


def is_water(blocks: np.ndarray, x: int, y: int, z: int) -> bool:
    """Whether cell ``(x, y, z)`` is inside the world and holds water."""
    if not in_columns(blocks, x, y) or not 0 <= z < blocks.shape[2]:
        return False
    return bool(LIQUID[blocks[x, y, z]])


def settle(blocks: np.ndarray, x: int, y: int, z: int) -> int:
    """Feet height after falling from ``z`` in column ``(x, y)``: on solid ground or swimming."""
    while True:
        if is_water(blocks, x, y, z):
            # Swimmers float up to the top water block of the pool they are in.
            while is_water(blocks, x, y, z + 1) and not is_solid(blocks, x, y, z + 2):
                z += 1
            return z
        if is_solid(blocks, x, y, z - 1):
            return z
        z -= 1


def column_top(blocks: np.ndarray, x: int, y: int) -> int:
    """Feet height of something dropped into column ``(x, y)`` from above the world."""
    return settle(blocks, x, y, blocks.shape[2])


def fits(blocks: np.ndarray, x: int, y: int, z: int) -> bool:
    """Whether a two-cell tall body fits with its feet at ``(x, y, z)``."""
    return not is_solid(blocks, x, y, z) and not is_solid(blocks, x, y, z + 1)


def step_agent(
    blocks: np.ndarray,
    x: int,
    y: int,
    z: int,
    facing: int,
    action: int,
    max_step: int = 1,
) -> tuple[int, int, int, int]:
    """Apply one action to the pose ``(x, y, z, facing)`` and return the new pose."""
    if action == TURN_LEFT:
        return x, y, z, (facing - 1) % 4
    if action == TURN_RIGHT:
        return x, y, z, (facing + 1) % 4
    if action == JUMP:
        return x, y, z, facing
    if action not in (FORWARD, JUMP_FORWARD):
        raise ValueError(f"unknown action {action}; expected 0..{len(ACTION_NAMES) - 1}")
    dx, dy = FACING_VECTORS[facing]
    nx, ny = x + dx, y + dy
    if not in_columns(blocks, nx, ny):
        return x, y, z, facing
    climbs = range(max_step + 1) if action == JUMP_FORWARD else range(1)
    for h in climbs:
        if h > 0 and is_solid(blocks, x, y, z + h + 1):
            break  # the ceiling above the agent stops any higher jump
        if fits(blocks, nx, ny, z + h):
            return nx, ny, settle(blocks, nx, ny, z + h), facing
    return x, y, z, facing
