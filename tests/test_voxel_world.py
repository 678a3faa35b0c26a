"""The voxel world without rendering: terrain, physics, occupancy grid, animals, sky, map."""

from __future__ import annotations

import numpy as np
import pytest

from geql.envs.voxel.render.mapview import top_down_map
from geql.envs.voxel.sim.blocks import LIQUID, N_BLOCK_TYPES, SOLID, Block
from geql.envs.voxel.sim.creatures import Herd
from geql.envs.voxel.sim.occupancy import occupancy_grid
from geql.envs.voxel.sim.physics import (
    FORWARD,
    JUMP,
    JUMP_FORWARD,
    TURN_LEFT,
    TURN_RIGHT,
    column_top,
    settle,
    step_agent,
)
from geql.envs.voxel.sim.terrain import generate_blocks, generate_terrain
from geql.envs.voxel.sim.weather import Weather
from geql.envs.voxel.sim.world import Pose, World
from geql.errors import ConfigError

SEA = 20


@pytest.fixture(scope="module")
def terrain() -> np.ndarray:
    return generate_blocks(7)


def flat(size=(8, 8, 10), floor: int = 2) -> np.ndarray:
    """A stone slab whose top is at ``floor - 1``: agents stand with feet at ``floor``."""
    blocks = np.zeros(size, dtype=np.uint8)
    blocks[:, :, :floor] = Block.STONE
    return blocks


# -- terrain ------------------------------------------------------------------------------------


def test_same_seed_same_world_and_other_seed_differs(terrain):
    assert np.array_equal(generate_blocks(7), terrain)
    assert not np.array_equal(generate_blocks(8), terrain)
    assert terrain.shape == (128, 128, 64) and terrain.dtype == np.uint8
    assert terrain.max() < N_BLOCK_TYPES


def test_bedrock_floor_and_water_only_below_sea_level(terrain):
    assert np.all(terrain[:, :, 0] == Block.BEDROCK)
    water = terrain == Block.WATER
    assert water.any()
    assert not water[:, :, SEA:].any()
    # Every column whose ground lies under the sea is flooded up to the surface.
    ground = np.array(
        [[column_top(terrain, x, y) for y in range(0, 128, 9)] for x in range(0, 128, 9)]
    )
    wet = terrain[::9, ::9, SEA - 1] == Block.WATER
    assert wet.any() and np.all(ground[wet] == SEA - 1)


def test_terrain_has_the_minecraft_ingredients(terrain):
    counts = np.bincount(terrain.ravel(), minlength=N_BLOCK_TYPES)
    for block in (
        Block.GRASS,
        Block.DIRT,
        Block.STONE,
        Block.SAND,
        Block.GRAVEL,
        Block.LOG,
        Block.LEAVES,
        Block.SNOW,
        Block.WATER,
    ):
        assert counts[block] > 0, block.name
    solid = SOLID[terrain]
    top = 63 - np.argmax(solid[:, :, ::-1], axis=2)
    assert top.std() > 3 and top.max() - top.min() > 20  # hills and mountains, not a plain
    # Caves: air enclosed below the top solid block of a column.
    below = np.arange(64)[None, None, :] < top[:, :, None]
    assert np.count_nonzero(below & (terrain == Block.AIR)) > 1000


def test_trees_are_logs_under_leaves(terrain):
    xs, ys, zs = np.nonzero(terrain == Block.LOG)
    top_logs = [
        (x, y, z) for x, y, z in zip(xs, ys, zs, strict=True) if terrain[x, y, z + 1] != Block.LOG
    ]
    assert len(top_logs) > 20
    assert all(terrain[x, y, z + 1] == Block.LEAVES for x, y, z in top_logs)


def test_generate_terrain_returns_a_world_and_validates_size():
    world = generate_terrain(3, size=(48, 48, 40), sea_level=SEA, animals=4, weather=False)
    assert isinstance(world, World) and world.shape == (48, 48, 40)
    assert len(world.herd) == 4 and world.creature_boxes().shape == (4, 9)
    start = world.sky.time_of_day
    for _ in range(10):
        world.tick()
    assert world.sky.time_of_day == pytest.approx(start + 10 / 2400) and world.sky.rain == 0
    again = generate_terrain(3, size=(48, 48, 40), sea_level=SEA, animals=4, weather=False)
    for _ in range(10):
        again.tick()
    assert np.array_equal(again.herd.positions, world.herd.positions)
    with pytest.raises(ConfigError):
        generate_blocks(0, size=(4, 4, 64))
    with pytest.raises(ConfigError):
        generate_blocks(0, size=(32, 32, 40), sea_level=30)


# -- physics ------------------------------------------------------------------------------------


def test_forward_turns_and_edges():
    b = flat()
    assert step_agent(b, 3, 3, 2, 0, FORWARD) == (3, 4, 2, 0)
    assert step_agent(b, 3, 3, 2, 1, FORWARD) == (4, 3, 2, 1)
    assert step_agent(b, 3, 3, 2, 2, FORWARD) == (3, 2, 2, 2)
    assert step_agent(b, 3, 3, 2, 3, FORWARD) == (2, 3, 2, 3)
    assert step_agent(b, 3, 7, 2, 0, FORWARD) == (3, 7, 2, 0)  # the world edge is a wall
    assert step_agent(b, 0, 3, 2, 3, JUMP_FORWARD) == (0, 3, 2, 3)
    assert step_agent(b, 3, 3, 2, 0, TURN_LEFT) == (3, 3, 2, 3)
    assert step_agent(b, 3, 3, 2, 0, TURN_RIGHT) == (3, 3, 2, 1)
    assert step_agent(b, 3, 3, 2, 2, JUMP) == (3, 3, 2, 2)  # jump lands where it started
    with pytest.raises(ValueError):
        step_agent(b, 3, 3, 2, 0, 9)


def test_walls_at_feet_or_head_block_walking():
    b = flat()
    b[3, 4, 2] = Block.STONE  # a step up at feet level
    assert step_agent(b, 3, 3, 2, 0, FORWARD) == (3, 3, 2, 0)
    b = flat()
    b[3, 4, 3] = Block.LEAVES  # only the head cell is blocked
    assert step_agent(b, 3, 3, 2, 0, FORWARD) == (3, 3, 2, 0)
    assert step_agent(b, 3, 3, 2, 0, JUMP_FORWARD) == (3, 3, 2, 0)


def test_jump_forward_climbs_at_most_max_step():
    b = flat()
    b[3, 4, 2] = Block.DIRT
    assert step_agent(b, 3, 3, 2, 0, JUMP_FORWARD) == (3, 4, 3, 0)
    b[3, 4, 3] = Block.DIRT  # now a two-block step
    assert step_agent(b, 3, 3, 2, 0, JUMP_FORWARD) == (3, 3, 2, 0)
    assert step_agent(b, 3, 3, 2, 0, JUMP_FORWARD, max_step=2) == (3, 4, 4, 0)
    # Without a step jump + forward is a plain move.
    assert step_agent(flat(), 3, 3, 2, 0, JUMP_FORWARD) == (3, 4, 2, 0)


def test_ceiling_stops_the_climb():
    b = flat()
    b[3, 4, 2] = Block.DIRT
    b[3, 3, 4] = Block.STONE  # right above the agent's head
    assert step_agent(b, 3, 3, 2, 0, JUMP_FORWARD) == (3, 3, 2, 0)
    b = flat()
    b[3, 4, 2] = Block.DIRT
    b[3, 4, 4] = Block.STONE  # no head room on the ledge
    assert step_agent(b, 3, 3, 2, 0, JUMP_FORWARD) == (3, 3, 2, 0)


def test_falls_any_height():
    b = flat(floor=2)
    b[3, 3, 2:8] = Block.STONE  # a pillar top at z=7
    assert step_agent(b, 3, 3, 8, 0, FORWARD) == (3, 4, 2, 0)
    assert settle(b, 3, 3, 9) == 8
    assert column_top(b, 3, 3) == 8 and column_top(b, 0, 0) == 2


def test_swimming_at_the_surface():
    b = flat(floor=1)
    b[:, :4, 1:4] = Block.WATER  # a pool, surface block at z=3, south of y=4
    b[:, 4:, 1:4] = Block.SAND  # a bank whose top is at z=3: standing on it means feet at z=4
    assert settle(b, 2, 1, 9) == 3  # falling into water stops in the top water block
    assert step_agent(b, 2, 1, 3, 1, FORWARD) == (3, 1, 3, 1)  # swims along the surface
    assert step_agent(b, 2, 3, 3, 0, FORWARD) == (2, 3, 3, 0)  # the bank is a step up
    assert step_agent(b, 2, 3, 3, 0, JUMP_FORWARD) == (2, 4, 4, 0)  # climbs out
    assert step_agent(b, 2, 4, 4, 2, FORWARD) == (2, 3, 3, 2)  # walks back into the water


def test_world_act_and_elevation():
    world = World(flat(), sea_level=1, agent=Pose(3, 3, 2))
    world.act(FORWARD)
    assert world.agent.position == (3, 4, 2) and world.elevation == 1
    info = world.info()
    assert info["position"] == (3, 4, 2) and info["sea_level"] == 1
    with pytest.raises(ConfigError):
        World(np.zeros((4, 4), dtype=np.uint8), sea_level=1)


# -- occupancy grid -----------------------------------------------------------------------------


def test_occupancy_of_open_ground_is_the_floor_only():
    grid = occupancy_grid(flat(), 3, 3, 2, 0).reshape(4, 3, 3)
    assert grid.dtype == np.int8
    assert np.all(grid[0] == 1) and np.all(grid[1:] == 0)


@pytest.mark.parametrize(
    ("facing", "index"),
    [(0, 9 + 3 * 1 + 2), (1, 9 + 0 + 1), (2, 9 + 3 * 1 + 0), (3, 9 + 3 * 2 + 1)],
)
def test_occupancy_is_egocentric(facing, index):
    b = flat()
    b[4, 3, 2] = Block.STONE  # east of the agent, at feet level
    grid = occupancy_grid(b, 3, 3, 2, facing)
    assert grid[index] == 1 and grid[9:].sum() == 1


def test_occupancy_levels_water_and_world_edge():
    b = flat()
    b[3, 4, 4] = Block.WATER  # ahead, above the head
    b[3, 3, 3] = Block.LEAVES  # in the agent's own head cell
    grid = occupancy_grid(b, 3, 3, 2, 0).reshape(4, 3, 3)
    assert grid[3, 0, 1] == 1 and grid[2, 1, 1] == 1 and grid.sum() == 11
    corner = occupancy_grid(flat(), 0, 0, 2, 0).reshape(4, 3, 3)
    # Facing north at the south-west corner: the left column and the row behind are off the map.
    assert np.all(corner[:, :, 0] == 1) and np.all(corner[:, 2, :] == 1)
    assert corner[1:, :2, 1:].sum() == 0
    assert occupancy_grid(flat(floor=0), 3, 3, 0, 0).reshape(4, 3, 3)[0].sum() == 9  # below z=0


# -- animals ------------------------------------------------------------------------------------


def test_animals_walk_legally_and_reproducibly(terrain):
    def run(seed):
        herd = Herd.spawn(terrain, np.random.default_rng(seed), 10, (64, 64), radius=20)
        track = [herd.positions.copy()]
        for _ in range(60):
            herd.step(terrain, agent_cell=(64, 64))
            track.append(herd.positions.copy())
        return herd, np.array(track)

    herd, track = run(5)
    assert len(herd) == 10 and np.array_equal(track, run(5)[1])
    assert not np.array_equal(track, run(6)[1])
    moved = np.abs(np.diff(track[:, :, :2], axis=0)).sum(axis=2)
    assert moved.max() <= 1 and moved.sum() > 100
    rises = np.diff(track[:, :, 2], axis=0)
    assert rises.max() <= 1 and rises.min() >= -2
    for x, y, z in track.reshape(-1, 3):
        assert not SOLID[terrain[x, y, z]] and not SOLID[terrain[x, y, z + 1]]
        assert not LIQUID[terrain[x, y, z]] and SOLID[terrain[x, y, z - 1]]
        assert (x, y) != (64, 64)
    boxes = herd.boxes()
    assert boxes.shape == (10, 9) and boxes.dtype == np.float64
    assert np.all(boxes[:, 3:6] > boxes[:, :3]) and np.all(boxes[:, 6:] <= 255)
    assert np.allclose(boxes[:, 2], track[-1, :, 2])


# -- sky ----------------------------------------------------------------------------------------


def test_clock_runs_wraps_and_can_stop():
    sky = Weather(time_of_day=0.9, day_length=10, weather=False)
    for _ in range(2):
        sky.step()
    assert sky.time_of_day == pytest.approx(0.1)
    assert sky.cloud_offset > 0 and sky.rain == 0 and sky.fog == 0
    still = Weather(time_of_day=0.3, day_night=False)
    still.step()
    assert still.time_of_day == 0.3
    with pytest.raises(ConfigError):
        Weather(day_length=0)


def test_weather_changes_reproducibly_and_eases():
    def run(seed):
        sky = Weather(change_prob=0.05, rng=np.random.default_rng(seed))
        history = []
        for _ in range(400):
            sky.step()
            history.append((sky.condition, sky.rain, sky.fog))
        return history

    history = run(1)
    assert history == run(1)
    assert {c for c, _, _ in history} == {"clear", "rain", "fog"}
    rains = np.array([r for _, r, _ in history])
    assert np.abs(np.diff(rains)).max() <= 0.05 + 1e-12 and rains.max() == 1.0


# -- map ----------------------------------------------------------------------------------------


def test_top_down_map_draws_the_path(terrain):
    path = [(10, 10, 30), (10, 40, 30), (40, 40, 30)]
    image = top_down_map(terrain, path, scale=2)
    assert image.shape == (256, 256, 3) and image.dtype == np.uint8
    # North is up: the path's start (y=10) is near the bottom, drawn as a white dot.
    assert tuple(image[256 - 21, 21]) == (255, 255, 255)
    assert tuple(image[256 - 81, 81]) == (220, 20, 20)
