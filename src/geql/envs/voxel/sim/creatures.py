"""Wandering animals: pig-, cow- and sheep-coloured boxes on seeded random walks.

Each step every animal either keeps still (probability ``rest_prob``), keeps walking the way it
faces, or turns to a random direction first, then tries to move one cell. A move is allowed
only if the target column is inside the world, the animal fits there (its feet and head cells
are not solid) after at most a one-block step up, it lands at most ``max_drop`` blocks lower,
the landing cell is not water, and it is not the agent's column. The agent itself walks through
animals, as the paper's agent never had to fight for a cell.
"""

from __future__ import annotations

import numpy as np

from geql.envs.voxel.sim.blocks import LIQUID, SOLID, Block
from geql.envs.voxel.sim.physics import (
    FACING_VECTORS,
    column_top,
    fits,
    in_columns,
    is_solid,
    settle,
)

# kind: (name, rgb colour, width, length, height) in blocks
ANIMAL_KINDS: tuple[tuple[str, tuple[int, int, int], float, float, float], ...] = (
    ("pig", (240, 160, 160), 0.8, 1.0, 0.9),
    ("cow", (82, 58, 40), 0.8, 1.2, 1.4),
    ("sheep", (226, 226, 220), 0.8, 1.1, 1.3),
)


class Herd:
    """A group of animals and their random walks.

    Attributes
    ----------
    kinds : (n,) int index into ``ANIMAL_KINDS``.
    positions : (n, 3) int cells ``(x, y, z)`` with ``z`` the feet height.
    headings : (n,) int facing 0..3.
    """

    def __init__(
        self,
        kinds: np.ndarray,
        positions: np.ndarray,
        headings: np.ndarray,
        rng: np.random.Generator,
        rest_prob: float = 0.3,
        turn_prob: float = 0.25,
        max_drop: int = 2,
    ) -> None:
        self.kinds = np.asarray(kinds, dtype=np.int64)
        self.positions = np.asarray(positions, dtype=np.int64).reshape(-1, 3)
        self.headings = np.asarray(headings, dtype=np.int64)
        self.rng = rng
        self.rest_prob = float(rest_prob)
        self.turn_prob = float(turn_prob)
        self.max_drop = int(max_drop)

    def __len__(self) -> int:
        return len(self.kinds)

    @classmethod
    def spawn(
        cls,
        blocks: np.ndarray,
        rng: np.random.Generator,
        count: int,
        center: tuple[int, int],
        radius: int = 12,
        **options,
    ) -> Herd:
        """Place ``count`` animals on dry land within ``radius`` columns of ``center``."""
        cells: list[tuple[int, int, int]] = []
        taken = {tuple(center)}
        for _ in range(count * 30):
            if len(cells) == count:
                break
            x = int(center[0] + rng.integers(-radius, radius + 1))
            y = int(center[1] + rng.integers(-radius, radius + 1))
            if not in_columns(blocks, x, y) or (x, y) in taken:
                continue
            z = column_top(blocks, x, y)
            if LIQUID[blocks[x, y, min(z, blocks.shape[2] - 1)]] or is_solid(blocks, x, y, z + 1):
                continue
            below = blocks[x, y, z - 1]
            if not SOLID[below] or below in (Block.LEAVES, Block.LOG):  # not on tree tops
                continue
            cells.append((x, y, z))
            taken.add((x, y))
        kinds = rng.integers(0, len(ANIMAL_KINDS), size=len(cells))
        headings = rng.integers(0, 4, size=len(cells))
        positions = np.array(cells, dtype=np.int64).reshape(-1, 3)
        return cls(kinds, positions, headings, rng, **options)

    def _target(
        self, blocks: np.ndarray, x: int, y: int, z: int, heading: int
    ) -> tuple[int, int, int] | None:
        dx, dy = FACING_VECTORS[heading]
        nx, ny = x + dx, y + dy
        if not in_columns(blocks, nx, ny):
            return None
        for rise in (0, 1):
            if rise and is_solid(blocks, x, y, z + 2):
                return None
            if fits(blocks, nx, ny, z + rise):
                nz = settle(blocks, nx, ny, z + rise)
                if z - nz > self.max_drop or LIQUID[blocks[nx, ny, min(nz, blocks.shape[2] - 1)]]:
                    return None
                return nx, ny, nz
        return None

    def step(self, blocks: np.ndarray, agent_cell: tuple[int, int] | None = None) -> None:
        """Move every animal by at most one cell (see the module docstring for the rules)."""
        occupied = {(int(px), int(py)) for px, py, _ in self.positions}
        if agent_cell is not None:
            occupied.add((int(agent_cell[0]), int(agent_cell[1])))
        for i in range(len(self)):
            draw = self.rng.random()
            turn = self.rng.integers(0, 4)
            if draw < self.rest_prob:
                continue
            if draw < self.rest_prob + self.turn_prob:
                self.headings[i] = turn
            x, y, z = (int(v) for v in self.positions[i])
            target = self._target(blocks, x, y, z, int(self.headings[i]))
            if target is None or target[:2] in occupied:
                # Blocked animals turn around some of the time, so they do not stare at walls.
                self.headings[i] = turn
                continue
            occupied.discard((x, y))
            occupied.add(target[:2])
            self.positions[i] = target

    def boxes(self) -> np.ndarray:
        """The renderer's ``(n, 9)`` float64 array: min corner, max corner, colour."""
        out = np.zeros((len(self), 9), dtype=np.float64)
        for i, (kind, (x, y, z), heading) in enumerate(
            zip(self.kinds, self.positions, self.headings, strict=True)
        ):
            _, colour, width, length, height = ANIMAL_KINDS[int(kind)]
            along_y = heading % 2 == 0
            half_x = (width if along_y else length) / 2.0
            half_y = (length if along_y else width) / 2.0
            cx, cy = x + 0.5, y + 0.5
            out[i, :6] = (cx - half_x, cy - half_y, z, cx + half_x, cy + half_y, z + height)
            out[i, 6:] = colour
        return out
