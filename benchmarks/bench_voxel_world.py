"""Voxel world speed: terrain generation and full env steps per second, measured in one run.

    .venv/bin/python benchmarks/bench_voxel_world.py [--repeats 5] [--steps 200] [--json PATH]

Prints, as a Markdown table (``--json`` also writes it for docs/data/, ``table_json.py``), the
median generation time of a 128 x 128 x 64 world against the 0.3 s target, and the steps per
second of both visual tasks at the paper's 320 x 240 with and without the rendering
(the world-only figure is the physics, animals, sky and occupancy grid), so the ratio shows
where the time goes.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import table_json

from geql.envs.hill_climb import VisualHillClimbingEnv
from geql.envs.visual_grid import VisualGridWorldEnv
from geql.envs.voxel.sim.terrain import generate_blocks


def time_generation(repeats: int) -> list[float]:
    generate_blocks(999)  # first call pays numpy's one-off costs
    times = []
    for seed in range(repeats):
        start = time.perf_counter()
        generate_blocks(seed)
        times.append(time.perf_counter() - start)
    return times


class _NoFrame:
    """Stands in for the renderer so the world's own cost can be measured alone."""

    def render(self, blocks, eye, yaw, pitch=0.0, sky=None, creatures=None, out=None):
        return out


def steps_per_second(env, steps: int, seed: int = 0) -> float:
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    env.step(0)  # compile / warm up
    start = time.perf_counter()
    for i in range(steps):
        _, _, terminated, truncated, _ = env.step(int(rng.integers(env.action_space.n)))
        if terminated or truncated or i % 80 == 79:
            env.reset(seed=seed + i)
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--steps", type=int, default=200)
    table_json.add_option(parser)
    args = parser.parse_args()
    table_json.check(parser, args.json)
    out = table_json.Recorder(args.json, "benchmarks/bench_voxel_world.py")

    times = time_generation(args.repeats)
    median = statistics.median(times)
    out("| quantity | measured | target |")
    out("|---|---:|---|")
    out(
        f"| terrain generation, 128 x 128 x 64 | {median * 1000:.0f} ms (median of {len(times)} "
        f"seeds; min {min(times) * 1000:.1f}, max {max(times) * 1000:.1f}) | < 300 ms |"
    )
    start = time.perf_counter()
    VisualHillClimbingEnv()
    built = (time.perf_counter() - start) * 1000
    out(f"| Visual Hill Climbing env construction | {built:.0f} ms | |")

    for name, make in (
        ("Visual Grid World", VisualGridWorldEnv),
        ("Visual Hill Climbing", VisualHillClimbingEnv),
    ):
        full = steps_per_second(make(), args.steps)
        bare = make()
        bare.camera._renderer = _NoFrame()
        world_only = steps_per_second(bare, args.steps * 5)
        out(
            f"| {name}, full env steps/s at 320 x 240 | {full:,.0f} ({world_only:,.0f} without "
            f"the frame; rendering {100 * (1 - full / world_only):.0f}% of a step) | |"
        )
    out.write()


if __name__ == "__main__":
    main()
