"""Visual Grid World (section 5 of Abel et al. 2016): walk a 6 x 6 voxel arena to a blue pillar.

See :class:`VisualGridWorldEnv` for the arena, spaces, rewards and episode ends.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from geql.envs.capabilities import EPISODE_INFO
from geql.envs.voxel.render.camera import Camera, FirstPersonRender, observation_space
from geql.envs.voxel.sim.blocks import Block
from geql.envs.voxel.sim.terrain import fractal_noise, plant_trees
from geql.envs.voxel.sim.weather import Weather
from geql.envs.voxel.sim.world import Pose, World
from geql.errors import ConfigError

GRID_SIZE = 6
GOAL_CELL = (5, 5)
START_CELL = (0, 0)
MOVES: tuple[tuple[int, int], ...] = ((0, 1), (1, 0), (0, -1), (-1, 0))
ARENA_ORIGIN = (21, 21)
WORLD_SHAPE = (48, 48, 28)
FLOOR_Z = 4  # the agent's feet height on the arena floor


def build_arena(scenery_seed: int = 0) -> np.ndarray:
    """The block array of the arena and its surroundings (see :class:`VisualGridWorldEnv`)."""
    sx, sy, sz = WORLD_SHAPE
    ox, oy = ARENA_ORIGIN
    rng = np.random.default_rng(np.random.SeedSequence([int(scenery_seed), 0x6A1D]))
    blocks = np.zeros(WORLD_SHAPE, dtype=np.uint8)

    # Hills grow with the distance from the arena, so the wall is never buried.
    xs, ys = np.meshgrid(np.arange(sx), np.arange(sy), indexing="ij")
    gap = np.maximum(
        np.maximum(ox - 1 - xs, xs - (ox + GRID_SIZE)),
        np.maximum(oy - 1 - ys, ys - (oy + GRID_SIZE)),
    )
    bumps = 1.0 + fractal_noise(rng, (sx, sy), 14.0, octaves=3) * 1.6
    rise = np.clip(np.maximum(gap - 4, 0) * 0.45 * bumps, 0, 12)
    height = (FLOOR_Z + np.rint(rise)).astype(np.int32)
    z = np.arange(sz)[None, None, :]
    blocks[z < height[:, :, None]] = Block.DIRT
    blocks[(z < height[:, :, None] - 3)] = Block.STONE
    blocks[z == height[:, :, None] - 1] = Block.GRASS
    blocks[:, :, 0] = Block.BEDROCK

    plant_trees(rng, blocks, height, sea_level=FLOOR_Z - 1, spacing=6, allowed=gap >= 3)
    for colour in (Block.WOOL_RED, Block.WOOL_YELLOW, Block.WOOL_WHITE) * 2:
        for _ in range(50):
            x, y = int(rng.integers(2, sx - 2)), int(rng.integers(2, sy - 2))
            h = int(height[x, y])
            if gap[x, y] >= 2 and blocks[x, y, h] == Block.AIR:
                blocks[x, y, h : h + int(rng.integers(2, 5))] = colour
                break

    floor = FLOOR_Z - 1
    blocks[ox - 1 : ox + GRID_SIZE + 1, oy - 1 : oy + GRID_SIZE + 1, FLOOR_Z:] = Block.AIR
    blocks[ox - 1 : ox + GRID_SIZE + 1, oy - 1 : oy + GRID_SIZE + 1, floor] = Block.COBBLESTONE
    blocks[ox - 1 : ox + GRID_SIZE + 1, oy - 1 : oy + GRID_SIZE + 1, FLOOR_Z] = Block.COBBLESTONE
    checker = (np.add.outer(np.arange(GRID_SIZE), np.arange(GRID_SIZE)) % 2).astype(bool)
    tiles = np.where(checker, Block.WOOL_WHITE, Block.PLANKS).astype(np.uint8)
    blocks[ox : ox + GRID_SIZE, oy : oy + GRID_SIZE, floor] = tiles
    blocks[ox : ox + GRID_SIZE, oy : oy + GRID_SIZE, FLOOR_Z] = Block.AIR
    gx, gy = ox + GOAL_CELL[0], oy + GOAL_CELL[1]
    blocks[gx, gy, floor] = Block.WOOL_BLUE
    blocks[gx + 1, gy + 1, FLOOR_Z : FLOOR_Z + 5] = Block.WOOL_BLUE
    return blocks


def goal_distance(cell: tuple[int, int]) -> float:
    """Euclidean distance in cells from ``cell`` to the goal cell."""
    return math.hypot(GOAL_CELL[0] - cell[0], GOAL_CELL[1] - cell[1])


def grid_move(cell: tuple[int, int], action: int) -> tuple[int, int]:
    """The cell after ``action`` (moves into the wall stay put)."""
    dx, dy = MOVES[action]
    i, j = cell[0] + dx, cell[1] + dy
    if 0 <= i < GRID_SIZE and 0 <= j < GRID_SIZE:
        return (i, j)
    return cell


class VisualGridWorldEnv(FirstPersonRender, gym.Env):
    """Visual Grid World (section 5 of Abel et al. 2016): walk a 6 x 6 voxel arena to a pillar.

    Description
    -----------
    The arena is 6 x 6 cells, one block per cell, with cell ``(i, j)`` (``i`` east, ``j`` north)
    the block column ``(ARENA_ORIGIN[0] + i, ARENA_ORIGIN[1] + j)``. Its floor is a checkerboard
    of planks and white wool; a wall of cobblestone one block high rings it, low enough for the
    agent (eye 1.6 blocks above the floor) to see over it. The goal cell (5, 5), in the north-east
    corner, has a blue wool floor, and a blue wool pillar five blocks tall stands on the wall
    corner just beyond it. Outside the wall the world is a grass plain rising into hills, with
    trees and red, yellow and white wool columns at seeded places (``scenery_seed``), so every
    cell has its own view.

    Action Space
    ------------
    ``Discrete(4)``: 0 north, 1 east, 2 south, 3 west (``env.unwrapped.action_names``). The agent
    never rotates. A move into the arena wall leaves it in place.

    Observation Space
    -----------------
    ``Dict(rgb=Box(0, 255, (height, width, 3), uint8), occupancy=MultiBinary(36))``: the agent's
    first-person view (320 x 240 by default; the agent always faces north, level by default,
    ``pitch`` radians otherwise) and its 4 x 3 x 3 occupancy grid (see
    ``geql.envs.voxel.sim.occupancy``).

    Info: the ``info`` dict holds ``cell`` (i, j), ``position`` (x, y, z) of the block column,
    ``facing``, ``elevation``, ``sea_level``, ``time_of_day``.

    Rewards
    -------
    After each step, minus the Euclidean distance (in cells) from the agent's new cell to the goal
    cell (5, 5): -5 at distance 5, 0 on reaching the goal. The best return from the start,
    ``VisualGridWorldEnv.optimal_return()``, is about -32.39 (the paper says "roughly -31"): ten
    moves alternating east and north.

    Starting State
    --------------
    Cell (0, 0), facing north. All transitions are deterministic.

    Episode End
    -----------
    Terminated on reaching the goal cell. Truncated after 80 steps (``max_episode_steps=80`` at
    registration: the paper's 40 s at 2 actions per second).

    Arguments
    ---------
    render_mode : {None, "rgb_array"}, default None
        Rendering: ``"rgb_array"`` makes :meth:`render` return the current view.
    width : int, default 320
        Frame width in pixels.
    height : int, default 240
        Frame height in pixels.
    pitch : float, default 0.0
        View pitch in radians (negative looks down at the floor tiles). The default 0 keeps the
        renderer on its fast level-view path.
    scenery_seed : int, default 0
        Seed of the trees, hills and coloured columns around the arena.
    time_of_day : float, default 0.25
        Fixed time of day of the (still, clear) sky.

    Version History
    ---------------
    v0: the first version in geql, registered as ``geql/VisualGridWorld-v0``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2, EPISODE_INFO: ("elevation",)}
    action_names: tuple[str, ...] = ("north", "east", "south", "west")

    def __init__(
        self,
        render_mode: str | None = None,
        width: int = 320,
        height: int = 240,
        pitch: float = 0.0,
        scenery_seed: int = 0,
        time_of_day: float = 0.25,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.camera = Camera(width, height, pitch=pitch)
        self.observation_space = observation_space(width, height)
        self.action_space = spaces.Discrete(len(MOVES))
        self.world = World(
            build_arena(scenery_seed),
            sea_level=FLOOR_Z,
            sky=Weather(time_of_day=time_of_day, day_night=False, weather=False, cloud_speed=0.0),
        )
        self.cell = START_CELL
        self._place_agent()
        self._obs: dict[str, np.ndarray] | None = None

    def _place_agent(self) -> None:
        self.world.agent = Pose(
            ARENA_ORIGIN[0] + self.cell[0], ARENA_ORIGIN[1] + self.cell[1], FLOOR_Z, facing=0
        )

    def _info(self) -> dict[str, Any]:
        info = self.world.info()
        info["cell"] = self.cell
        return info

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.cell = START_CELL
        self._place_agent()
        self._obs = self.camera.observe(self.world)
        return self._obs, self._info()

    def step(self, action):
        if self._obs is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        if not self.action_space.contains(action):
            raise ValueError(f"action must be 0..3 ({', '.join(self.action_names)}), got {action}")
        self.cell = grid_move(self.cell, int(action))
        self._place_agent()
        self.world.tick()
        reward = -goal_distance(self.cell)
        terminated = self.cell == GOAL_CELL
        self._obs = self.camera.observe(self.world)
        return self._obs, reward, terminated, False, self._info()

    @staticmethod
    def optimal_return(horizon: int = 80) -> float:
        """The best return from the start within ``horizon`` steps, by backward induction."""
        cells = [(i, j) for i in range(GRID_SIZE) for j in range(GRID_SIZE)]
        value = {cell: 0.0 for cell in cells}
        for _ in range(horizon):
            new = {}
            for cell in cells:
                if cell == GOAL_CELL:
                    new[cell] = 0.0  # the episode is over: nothing more to collect
                    continue
                new[cell] = max(
                    -goal_distance(nxt) + value[nxt]
                    for nxt in (grid_move(cell, a) for a in range(len(MOVES)))
                )
            value = new
        return value[START_CELL]
