"""Frames per second of the voxel renderer at 320x240, measured side by side in one run.

Scenes: the generated world (``terrain.generate_blocks(0)``) at the hill-climbing start and from
its highest peak (the long-view worst case, view_distance 96), the Visual Grid World arena at
its start, and a procedural hilly 128x128x64 world of our own at ground level and from its peak;
pitch 0 (what both tasks use) and two pitched cases (resampled from a level view). Variants: the
column renderer (``method="columns"``, the default), the per-pixel ray caster it replaced
(``method="raycast"``) and the column renderer on all cores. Each rate is the mean over the four
facings, best of five rounds. Usage: ``python benchmarks/bench_render.py [--quick] [--json PATH]``;
prints a Markdown table, and with ``--json`` also writes it for docs/data/ (``table_json.py``).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import table_json

from geql.envs.voxel.render.renderer import Renderer, SkyLight
from geql.envs.voxel.sim.blocks import Block


def hilly_world(seed: int = 0) -> np.ndarray:
    """128x128x64 hills from a sin heightmap, with stone, dirt, grass, a sea and trees."""
    sx, sy, sz, sea = 128, 128, 64, 19
    x, y = np.mgrid[0:sx, 0:sy]
    h = (20 + 6 * np.sin(x / 9.0) + 5 * np.cos(y / 11.0) + 3 * np.sin((x + y) / 5.0)).astype(int)
    z = np.arange(sz)[None, None, :]
    top = h[..., None]
    b = np.zeros((sx, sy, sz), np.uint8)
    b[z < top - 3] = Block.STONE
    b[(z >= top - 3) & (z < top - 1)] = Block.DIRT
    b[z == top - 1] = Block.GRASS
    b[(z < sea) & (b == 0)] = Block.WATER
    b[(z == top - 1) & (top <= sea)] = Block.SAND
    rng = np.random.default_rng(seed)
    for _ in range(60):
        tx, ty = rng.integers(3, sx - 3, 2)
        g = h[tx, ty]
        if g > sea:
            b[tx - 2 : tx + 3, ty - 2 : ty + 3, g + 3 : g + 6] = Block.LEAVES
            b[tx - 1 : tx + 2, ty - 1 : ty + 2, g + 6] = Block.LEAVES
            b[tx, ty, g : g + 5] = Block.LOG
    return b


def ground_eye(blocks: np.ndarray, x: int, y: int) -> np.ndarray:
    solid = np.nonzero(blocks[x, y] != 0)[0]
    return np.array([x + 0.5, y + 0.5, (solid.max() + 1 if len(solid) else 0) + 1.6])


def peak_eye(blocks: np.ndarray) -> np.ndarray:
    height = np.where(blocks != 0, np.arange(blocks.shape[2]), -1).max(axis=2)
    x, y = np.unravel_index(np.argmax(height), height.shape)
    return np.array([x + 0.5, y + 0.5, height[x, y] + 2.6])


def fps(
    renderer: Renderer, blocks: np.ndarray, eye: np.ndarray, pitch: float, frames: int
) -> float:
    """Frames/s over the agent's four facings, the best of five rounds of ``frames`` frames.

    The machine is shared, so a round can lose the CPU for a while; the best round is the
    renderer's own speed (as ``timeit`` reports its minimum).
    """
    out = np.empty((renderer.height, renderer.width, 3), np.uint8)
    for yaw in (0.0, np.pi / 2):  # warm-up: compile and fill the caches
        renderer.render(blocks, eye, yaw, pitch, out=out)
    best = 0.0
    for _ in range(5):
        start = time.perf_counter()
        for k in range(frames):
            renderer.render(blocks, eye, (k % 4) * np.pi / 2, pitch, sky=SkyLight(), out=out)
        best = max(best, frames / (time.perf_counter() - start))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="few frames per case")
    table_json.add_option(parser)
    args = parser.parse_args()
    table_json.check(parser, args.json)
    frames = 8 if args.quick else 40

    from geql.envs.hill_climb import find_start
    from geql.envs.visual_grid import VisualGridWorldEnv
    from geql.envs.voxel.sim.terrain import DEFAULT_SEA_LEVEL, generate_blocks

    world = generate_blocks(0)
    x, y, z = find_start(world, DEFAULT_SEA_LEVEL)
    start = np.array([x + 0.5, y + 0.5, z + 1.6])
    grid = VisualGridWorldEnv()
    grid.reset(seed=0)
    hills = hilly_world()
    scenes = [
        ("terrain seed 0, hill-climb start", world, start, 0.0),
        ("terrain seed 0, peak, long view", world, peak_eye(world), 0.0),
        ("grid world, start", grid.world.blocks, grid.world.agent.eye(), 0.0),
        ("grid world, start, pitch -0.25", grid.world.blocks, grid.world.agent.eye(), -0.25),
        ("hills, ground level", hills, ground_eye(hills, 64, 40), 0.0),
        ("hills, peak, long view", hills, peak_eye(hills), 0.0),
        ("hills, peak, pitch -0.2", hills, peak_eye(hills), -0.2),
    ]

    variants = [
        ("columns, 1 thread", Renderer(320, 240)),
        ("raycast, 1 thread", Renderer(320, 240, method="raycast")),
        ("columns, all threads", Renderer(320, 240, parallel=True)),
    ]
    out = table_json.Recorder(args.json, "benchmarks/bench_render.py")
    out(f"320x240, view_distance 96, {frames} frames per case, frames/s\n")
    names = [name for name, _ in variants]
    out(f"| scene | {names[0]} | {names[1]} | columns / raycast | {names[2]} |")
    out("|---|---:|---:|---:|---:|")
    for label, blocks, eye, pitch in scenes:
        rates = [fps(r, blocks, eye, pitch, frames) for _, r in variants]
        ratio = rates[0] / rates[1]
        out(f"| {label} | {rates[0]:.0f} | {rates[1]:.0f} | {ratio:.1f}x | {rates[2]:.0f} |")
    out.write()


if __name__ == "__main__":
    main()
