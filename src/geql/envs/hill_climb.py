"""Visual Hill Climbing (section 5 of Abel et al. 2016): climb as high as you can in a voxel world.

See :class:`VisualHillClimbingEnv` for the world, spaces, rewards and episode ends.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from geql.envs.capabilities import EPISODE_INFO, STEP_INFO
from geql.envs.voxel.render.camera import Camera, FirstPersonRender, observation_space
from geql.envs.voxel.sim.blocks import LIQUID, SOLID, Block
from geql.envs.voxel.sim.creatures import Herd
from geql.envs.voxel.sim.physics import ACTION_NAMES, column_top, is_solid
from geql.envs.voxel.sim.terrain import DEFAULT_SEA_LEVEL, DEFAULT_SIZE, generate_blocks
from geql.envs.voxel.sim.weather import Weather
from geql.envs.voxel.sim.world import Pose, World
from geql.errors import ConfigError

DEFAULT_WORLD_SEED = 0


def find_start(blocks: np.ndarray, sea_level: int, radius: int = 3) -> tuple[int, int, int]:
    """The open dry land cell nearest the centre with feet at ``sea_level`` or one above.

    Open means every column within ``radius`` has its ground within two blocks of the start's,
    so the agent does not begin at the bottom of a gorge staring at a cliff (trees are ignored).
    """
    sx, sy, sz = blocks.shape
    ground = SOLID[blocks] & (blocks != Block.LOG) & (blocks != Block.LEAVES)
    top = sz - np.argmax(ground[:, :, ::-1], axis=2)  # feet height on the ground, trees aside
    xs, ys = np.meshgrid(np.arange(sx), np.arange(sy), indexing="ij")
    order = np.argsort(((xs - sx / 2) ** 2 + (ys - sy / 2) ** 2).ravel(), kind="stable")
    for flat in order:
        x, y = int(xs.flat[flat]), int(ys.flat[flat])
        if not (radius <= x < sx - radius and radius <= y < sy - radius):
            continue
        z = column_top(blocks, x, y)
        if not sea_level <= z <= sea_level + 1 or z >= sz - 2:
            continue
        ground = blocks[x, y, z - 1]
        if LIQUID[blocks[x, y, z]] or not SOLID[ground] or ground in (Block.LEAVES, Block.LOG):
            continue
        if is_solid(blocks, x, y, z + 1):
            continue
        around = top[x - radius : x + radius + 1, y - radius : y + radius + 1]
        if np.abs(around - z).max() > 2:
            continue
        return x, y, z
    raise ConfigError("this world has no open dry land at sea level to start on")


class VisualHillClimbingEnv(FirstPersonRender, gym.Env):
    """Visual Hill Climbing (section 5 of Abel et al. 2016): climb high in a voxel world.

    Description
    -----------
    The world comes from the terrain generator (``world_seed``; one fixed default world, as the
    paper used one): 128 x 128 x 64 blocks with hills, snowy mountains, a sea at height 20 with
    lakes and rivers, beaches, caves, pits and trees. Animals wander (``animals``), the sun rises
    and sets (``day_night``; a day is ``day_length`` steps) and rain or fog roll in (``weather``).

    Action Space
    ------------
    ``Discrete(5)``: 0 forward, 1 turn left, 2 turn right, 3 jump, 4 jump + forward
    (``env.unwrapped.action_names``). Movement rules: ``geql.envs.voxel.sim.physics`` (plain
    walking cannot step up; jump + forward climbs at most ``max_step`` blocks; falls have any
    height; water is swum at its surface; jump alone lands where it started).

    Observation Space
    -----------------
    ``Dict(rgb=Box(0, 255, (height, width, 3), uint8), occupancy=MultiBinary(36))``: the agent's
    first-person view (320 x 240 by default, with its arm in the corner when ``draw_arm``) and its
    4 x 3 x 3 occupancy grid (see ``geql.envs.voxel.sim.occupancy``).

    Info: the ``info`` dict holds ``position`` (x, y, z), ``facing``, ``elevation`` (feet height
    minus sea level), ``sea_level``, ``time_of_day``.

    Rewards
    -------
    After each step: the change of the agent's feet height (+N up, -N down) plus its elevation
    above the sea surface after the step divided by 1000.

    Starting State
    --------------
    A fixed cell: the dry land column nearest the world's centre whose ground is within one block
    of the sea surface, facing north. The reset seed draws the start time of day, the weather
    generator and the animals' places and walks, so a seed fixes the whole episode.

    Episode End
    -----------
    Never terminated; truncated after 80 steps (``max_episode_steps=80`` at registration: the
    paper's 40 s at 2 actions per second).

    Arguments
    ---------
    render_mode : {None, "rgb_array"}, default None
        Rendering: ``"rgb_array"`` makes :meth:`render` return the current view.
    world_seed : int, default 0
        Seed of the terrain (fixed for the env's life).
    width : int, default 320
        Frame width in pixels.
    height : int, default 240
        Frame height in pixels.
    animals : int or bool, default True
        Number of wandering animals (0 or False for none; True means 8).
    day_night : bool, default True
        Whether the clock runs; if False it stays noon.
    weather : bool, default True
        Whether rain and fog come and go.
    day_length : int, default 2400
        Steps per day.
    max_step : int, default 1
        Highest ledge jump + forward can climb.
    draw_arm : bool, default True
        Draw the agent's arm.

    Version History
    ---------------
    v0: the first version in geql, registered as ``geql/VisualHillClimbing-v0``.
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": 2,
        EPISODE_INFO: ("elevation",),
        STEP_INFO: ("elevation",),
    }
    action_names: tuple[str, ...] = ACTION_NAMES

    def __init__(
        self,
        render_mode: str | None = None,
        world_seed: int = DEFAULT_WORLD_SEED,
        width: int = 320,
        height: int = 240,
        animals: int | bool = True,
        day_night: bool = True,
        weather: bool = True,
        day_length: int = 2400,
        max_step: int = 1,
        draw_arm: bool = True,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        n_animals = 8 if animals is True else int(animals)
        if n_animals < 0:
            raise ConfigError(f"animals must be a non-negative count or a bool, got {animals}")
        if int(day_length) <= 0:
            raise ConfigError(f"day_length must be positive, got {day_length}")
        self.render_mode = render_mode
        self.world_seed = int(world_seed)
        self.n_animals = n_animals
        self.day_night = bool(day_night)
        self.weather = bool(weather)
        self.day_length = int(day_length)
        self.camera = Camera(width, height, draw_arm=draw_arm)
        self.observation_space = observation_space(width, height)
        self.action_space = spaces.Discrete(len(ACTION_NAMES))
        blocks = generate_blocks(self.world_seed, DEFAULT_SIZE, DEFAULT_SEA_LEVEL)
        self.start = find_start(blocks, DEFAULT_SEA_LEVEL)
        self.world = World(blocks, DEFAULT_SEA_LEVEL, agent=Pose(*self.start), max_step=max_step)
        self._obs: dict[str, np.ndarray] | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rng = self.np_random
        self.world.agent = Pose(*self.start, facing=0)
        self.world.steps = 0
        start_time = float(rng.random()) if self.day_night else 0.25
        self.world.sky = Weather(
            time_of_day=start_time,
            day_length=self.day_length,
            day_night=self.day_night,
            weather=self.weather,
            rng=np.random.default_rng(int(rng.integers(2**63))),
        )
        herd_rng = np.random.default_rng(int(rng.integers(2**63)))
        self.world.herd = (
            Herd.spawn(self.world.blocks, herd_rng, self.n_animals, self.start[:2])
            if self.n_animals
            else None
        )
        self._obs = self.camera.observe(self.world)
        return self._obs, self.world.info()

    def step(self, action):
        if self._obs is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        if not self.action_space.contains(action):
            raise ValueError(f"action must be 0..4 ({', '.join(self.action_names)}), got {action}")
        before = self.world.agent.z
        self.world.act(int(action))
        self.world.tick()
        after = self.world.agent.z
        reward = float(after - before) + (after - self.world.sea_level) / 1000.0
        self._obs = self.camera.observe(self.world)
        return self._obs, reward, False, False, self.world.info()
