"""Seeded Minecraft-like terrain: hills, mountains, sea, rivers, beaches, caves, pits and trees.

Everything is built from smooth value noise evaluated with separable (axis by axis)
interpolation, so a 128 x 128 x 64 world costs a handful of vectorized numpy passes. The only
Python loop is over trees (a few hundred small slice assignments).

Layers of a column whose top solid block is at ``z = H - 1``: bedrock at ``z = 0`` (and
patchily at ``z = 1``), stone, four blocks of dirt, then the surface block: grass on land, sand on
beaches (within two blocks of the sea surface), sand or gravel on the sea and river floor, stone
on cliffs, snow on peaks. Every air cell below the sea level above the ground is water.
"""

from __future__ import annotations

import numpy as np

from geql.envs.voxel.sim.blocks import Block
from geql.envs.voxel.sim.creatures import Herd
from geql.envs.voxel.sim.weather import Weather
from geql.envs.voxel.sim.world import World
from geql.errors import ConfigError

DEFAULT_SIZE = (128, 128, 64)
DEFAULT_SEA_LEVEL = 20


def _fade(t: np.ndarray) -> np.ndarray:
    # Smoothstep keeps the interpolated noise C1 so hills have no creases along lattice lines.
    return t * t * (3.0 - 2.0 * t)


def _axis_weights(n: int, period: float, offset: float) -> tuple[np.ndarray, np.ndarray]:
    coord = np.arange(n, dtype=np.float32) / np.float32(period) + np.float32(offset)
    index = np.floor(coord).astype(np.intp)
    return index, _fade(coord - index).astype(np.float32)


def value_noise(
    rng: np.random.Generator, shape: tuple[int, ...], periods: tuple[float, ...]
) -> np.ndarray:
    """Smooth noise in [-1, 1] on a grid of ``shape`` (2-D or 3-D), one lattice cell per period.

    Interpolation runs one axis at a time, so only the last pass touches the full grid.
    """
    lattice_shape = tuple(int(np.ceil(n / p)) + 3 for n, p in zip(shape, periods, strict=True))
    values = rng.random(lattice_shape, dtype=np.float32) * 2.0 - 1.0
    offsets = rng.random(len(shape))
    for axis, (n, period, offset) in enumerate(zip(shape, periods, offsets, strict=True)):
        index, weight = _axis_weights(n, period, offset)
        lower = np.take(values, index, axis=axis)
        upper = np.take(values, index + 1, axis=axis)
        view = [None] * len(shape)
        view[axis] = slice(None)
        w = weight[tuple(view)]
        values = lower + (upper - lower) * w
    return values


def fractal_noise(
    rng: np.random.Generator,
    shape: tuple[int, ...],
    period: float | tuple[float, ...],
    octaves: int = 4,
    persistence: float = 0.5,
) -> np.ndarray:
    """Sum of ``octaves`` value-noise layers, each half the period and ``persistence`` the weight.

    Normalized by the total weight, so the result stays in [-1, 1] (its spread is about 0.3).
    """
    periods = (period,) * len(shape) if np.isscalar(period) else tuple(period)
    total = np.zeros(shape, dtype=np.float32)
    amplitude, weight_sum = 1.0, 0.0
    for octave in range(octaves):
        scaled = tuple(max(p / 2.0**octave, 1.0) for p in periods)
        total += np.float32(amplitude) * value_noise(rng, shape, scaled)
        weight_sum += amplitude
        amplitude *= persistence
    return total / np.float32(weight_sum)


def _smoothstep(edge0: float, edge1: float, x: np.ndarray) -> np.ndarray:
    return _fade(np.clip((x - edge0) / (edge1 - edge0), 0.0, 1.0))


def _neighbour_extreme(height: np.ndarray, radius: int, fn) -> np.ndarray:
    padded = np.pad(height, radius, mode="edge")
    sx, sy = height.shape
    out = height.copy()
    for dx in range(-radius, radius + 1):
        for dy in range(-radius, radius + 1):
            out = fn(out, padded[radius + dx : radius + dx + sx, radius + dy : radius + dy + sy])
    return out


def height_map(rng: np.random.Generator, size: tuple[int, int, int], sea_level: int) -> np.ndarray:
    """Number of solid blocks in each column (the top solid block is at ``H - 1``)."""
    sx, sy, sz = size
    plane = (sx, sy)
    continent = fractal_noise(rng, plane, 64.0, octaves=5)
    mountain_mask = _smoothstep(0.05, 0.35, fractal_noise(rng, plane, 56.0, octaves=2))
    ridges = 1.0 - np.abs(fractal_noise(rng, plane, 28.0, octaves=3))
    river = np.abs(fractal_noise(rng, plane, 72.0, octaves=3))

    height = sea_level + 4.0 + 22.0 * continent
    height += mountain_mask * (6.0 + 22.0 * ridges**3)
    # Rivers pull the land down towards a bed three blocks under the sea surface; the valley
    # widens with the height of the land around it, so rivers run in valleys, not slot canyons.
    relief = np.clip(height - sea_level, 0.0, None)
    bank = _smoothstep(0.015, 0.05 + 0.006 * relief, river)
    height = np.minimum(height, (sea_level - 3.0) + bank * (height - sea_level + 4.0))
    # Peaks are squashed softly under the ceiling instead of being cut flat at it.
    knee, ceiling = sea_level + 16.0, float(sz - 12)
    span = ceiling - knee
    high = height > knee
    height[high] = knee + span * np.tanh((height[high] - knee) / span)
    return np.clip(np.rint(height), 4, sz - 12).astype(np.int32)


def _surface_layers(
    rng: np.random.Generator, blocks: np.ndarray, height: np.ndarray, sea_level: int
) -> None:
    sx, sy, sz = blocks.shape
    plane = (sx, sy)
    z = np.arange(sz, dtype=np.int32)[None, None, :]
    h = height[:, :, None]
    top = height - 1

    slope = _neighbour_extreme(height, 1, np.maximum) - _neighbour_extreme(height, 1, np.minimum)
    patch = fractal_noise(rng, plane, 10.0, octaves=2)
    snow_line = sea_level + 24 + np.rint(3.0 * fractal_noise(rng, plane, 16.0, octaves=2))

    surface = np.full(plane, Block.GRASS, dtype=np.uint8)
    filler = np.full(plane, Block.DIRT, dtype=np.uint8)
    beach = (top >= sea_level - 2) & (top <= sea_level + 1)
    sea_floor = top < sea_level - 2
    surface[beach], filler[beach] = Block.SAND, Block.SAND
    floor_gravel = sea_floor & (patch > 0.05)
    surface[sea_floor], filler[sea_floor] = Block.SAND, Block.SAND
    surface[floor_gravel], filler[floor_gravel] = Block.GRAVEL, Block.GRAVEL
    land = top > sea_level + 1
    surface[land & (patch > 0.45)] = Block.GRAVEL
    cliff = land & (slope >= 4)
    surface[cliff], filler[cliff] = Block.STONE, Block.STONE
    peak = top >= snow_line
    surface[peak], filler[peak] = Block.SNOW, Block.STONE

    blocks[z < h] = Block.STONE
    fill_zone = (z >= h - 4) & (z < h - 1)
    blocks[...] = np.where(fill_zone, filler[:, :, None], blocks)
    blocks[...] = np.where(z == h - 1, surface[:, :, None], blocks)
    blocks[(z >= h) & (z < sea_level)] = Block.WATER


def _carve_caves(
    rng: np.random.Generator, blocks: np.ndarray, height: np.ndarray, sea_level: int
) -> None:
    sx, sy, sz = blocks.shape
    shape = (sx, sy, sz)
    # Tunnels follow where two independent noise fields are both near zero (worm-like lines);
    # caverns are the rare high values of a third field.
    tunnel_a = value_noise(rng, shape, (20.0, 20.0, 10.0))
    tunnel_b = value_noise(rng, shape, (20.0, 20.0, 10.0))
    cavern = fractal_noise(rng, shape, (24.0, 24.0, 12.0), octaves=2)
    hollow = ((np.abs(tunnel_a) < 0.09) & (np.abs(tunnel_b) < 0.09)) | (cavern > 0.42)

    # Keep a roof of two blocks, except in pits, and stay away from the sea so water never
    # hangs next to an open cave.
    dry = _neighbour_extreme(height, 2, np.minimum) >= sea_level + 4
    pit = (fractal_noise(rng, (sx, sy), 12.0, octaves=2) > 0.38) & dry
    roof = np.where(pit, height, height - 2)[:, :, None]
    z = np.arange(sz)[None, None, :]
    carve = hollow & dry[:, :, None] & (z >= 3) & (z < roof)
    blocks[carve] = Block.AIR


def plant_trees(
    rng: np.random.Generator,
    blocks: np.ndarray,
    height: np.ndarray,
    sea_level: int,
    spacing: int = 5,
    allowed: np.ndarray | None = None,
) -> None:
    """Grow oak-like trees (a log trunk, a rounded crown of leaves) on grass in place.

    One candidate per ``spacing`` x ``spacing`` tile, kept more often where a forest noise is high;
    ``allowed`` (a boolean column mask) can forbid areas.
    """
    sx, sy, sz = blocks.shape
    forest = fractal_noise(rng, (sx, sy), 40.0, octaves=2)
    for gx in range(0, sx, spacing):
        for gy in range(0, sy, spacing):
            x = gx + int(rng.integers(0, spacing))
            y = gy + int(rng.integers(0, spacing))
            trunk = int(rng.integers(4, 7))
            keep = rng.random() < 0.25 + 0.9 * forest[min(x, sx - 1), min(y, sy - 1)]
            if not keep or not (2 <= x < sx - 2 and 2 <= y < sy - 2):
                continue
            if allowed is not None and not allowed[x, y]:
                continue
            h = int(height[x, y])
            if blocks[x, y, h - 1] != Block.GRASS or h <= sea_level or h + trunk + 2 >= sz:
                continue
            if blocks[x, y, h] != Block.AIR:  # a pit or cave opened the ground here
                continue
            top = h + trunk
            for dz, radius in ((-3, 2), (-2, 2), (-1, 1), (0, 1)):
                layer = blocks[x - radius : x + radius + 1, y - radius : y + radius + 1, top + dz]
                leafy = layer == Block.AIR
                if radius == 2:  # rounded corners look less like a cube
                    leafy[0, 0] = leafy[0, -1] = leafy[-1, 0] = leafy[-1, -1] = False
                layer[leafy] = Block.LEAVES
            blocks[x, y, h:top] = Block.LOG


def generate_blocks(
    seed: int, size: tuple[int, int, int] = DEFAULT_SIZE, sea_level: int = DEFAULT_SEA_LEVEL
) -> np.ndarray:
    """The terrain as a ``uint8`` array ``blocks[x, y, z]``; the same seed gives the same array."""
    sx, sy, sz = (int(n) for n in size)
    if min(sx, sy) < 8 or sz < 32:
        raise ConfigError(f"world size must be at least 8 x 8 x 32, got {size}")
    if not 8 <= sea_level <= sz - 16:
        raise ConfigError(f"sea_level must be in [8, {sz - 16}] for height {sz}, got {sea_level}")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x6E0C]))
    height = height_map(rng, (sx, sy, sz), sea_level)
    blocks = np.zeros((sx, sy, sz), dtype=np.uint8)
    _surface_layers(rng, blocks, height, sea_level)
    _carve_caves(rng, blocks, height, sea_level)
    plant_trees(rng, blocks, height, sea_level)
    blocks[:, :, 0] = Block.BEDROCK
    blocks[:, :, 1][rng.random((sx, sy)) < 0.5] = Block.BEDROCK
    return blocks


def generate_terrain(
    seed: int,
    size: tuple[int, int, int] = DEFAULT_SIZE,
    sea_level: int = DEFAULT_SEA_LEVEL,
    animals: int = 0,
    day_night: bool = True,
    weather: bool = True,
    day_length: int = 2400,
) -> World:
    """A :class:`~geql.envs.voxel.sim.world.World` on freshly generated terrain.

    The agent is dropped into the middle column facing north; ``animals`` of them are spawned
    around it; the sky starts at noon. The seed fixes the whole world, animals and weather too.
    """
    blocks = generate_blocks(seed, size, sea_level)
    sky_seed, herd_seed = np.random.SeedSequence([int(seed), 0x5C1E]).spawn(2)
    sky = Weather(
        day_length=day_length,
        day_night=day_night,
        weather=weather,
        rng=np.random.default_rng(sky_seed),
    )
    world = World(blocks, sea_level=sea_level, sky=sky)
    if animals:
        center = (world.agent.x, world.agent.y)
        world.herd = Herd.spawn(blocks, np.random.default_rng(herd_seed), int(animals), center)
    return world
