"""Per-frame cost of the visual featurizer at 320x240, SIFT vs ORB, side by side in one run.

Frames: a seeded random walk in each visual task (Visual Grid World and Visual Hill Climbing, 320
x 240, the paper's size). Each featurizer's codebook (k = 10) is fitted on that task's own walk.
Rows, per task, time per frame with the frame cache off (every frame detected afresh):

- ``detect + features`` for SIFT with no cap and with caps of 200 (the default) and 100 key
  points at contrast threshold 0.02 (the default), SIFT capped at 200 with OpenCV's default
  threshold 0.04, and ORB with its default cap of 500 and with 200;
- ``grid distances`` alone (the numpy step after detection, from stored key points);
- ``cache hit`` (a frame seen before: one hash of the pixels).

Each time is the best of several interleaved rounds over all frames; ``/ orb`` divides by the
default-capped ORB time of the same round set. OpenCV runs with one thread, as in experiment
workers that share the cores (``--threads N`` to change it). Usage:
``python benchmarks/bench_vision.py [--quick] [--threads N]``.
"""

from __future__ import annotations

import argparse
import time

import cv2
import gymnasium as gym
import numpy as np

import geql.envs  # noqa: F401  (registers the env ids)
from geql.vision import VisualFeaturizer, fit_codebook, grid_distances
from geql.vision.codebook import exploration_frames
from geql.vision.keypoints import KeypointDetector

# (detector, key-point cap, SIFT contrast threshold); the second is the default featurizer.
CASES = (
    ("sift", None, 0.02),
    ("sift", 200, 0.02),
    ("sift", 100, 0.02),
    ("sift", 200, 0.04),
    ("orb", None, 0.02),
    ("orb", 200, 0.02),
)
ORB = CASES[4]


def walk_frames(env_id: str, n_frames: int, seed: int) -> list[np.ndarray]:
    env = gym.make(env_id)
    frames = exploration_frames(env, n_frames, 1, np.random.default_rng(seed))
    env.close()
    return [obs["rgb"] for obs in frames]


def make_featurizer(
    detector: str, cap: int | None, contrast: float, frames: list[np.ndarray]
) -> VisualFeaturizer:
    keypoints = KeypointDetector(detector, cap, contrast)
    descriptors = np.concatenate([keypoints.detect(f)[1] for f in frames[::4]])
    codebook = fit_codebook(descriptors, 10, seed=0)
    return VisualFeaturizer(
        codebook.centres,
        codebook.empty_distance,
        detector,
        cap,
        contrast,
        n_occupancy=0,
        cache_size=0,
    )


def per_frame(fn, frames: list[np.ndarray]) -> float:
    start = time.perf_counter()
    for frame in frames:
        fn(frame)
    return (time.perf_counter() - start) / len(frames)


def bench_task(env_id: str, n_frames: int, rounds: int) -> None:
    frames = walk_frames(env_id, n_frames, seed=1)
    featurizers = {case: make_featurizer(*case, frames) for case in CASES}
    detected = {
        case: [f.keypoints.detect(frame) for frame in frames] for case, f in featurizers.items()
    }
    best = {case: np.inf for case in CASES}
    best_grid = {case: np.inf for case in CASES}
    for _ in range(rounds):
        for case, featurizer in featurizers.items():
            best[case] = min(best[case], per_frame(featurizer.visual_features, frames))
            found = iter(detected[case])
            best_grid[case] = min(
                best_grid[case],
                per_frame(
                    lambda _, f=featurizer, it=found: grid_distances(
                        *next(it), f.codebook, (320, 240), f.empty_distance
                    ),
                    frames,
                ),
            )
    cached = VisualFeaturizer(
        featurizers[CASES[1]].codebook, featurizers[CASES[1]].empty_distance, n_occupancy=0
    )
    for frame in frames:
        cached.visual_features(frame)
    hit = min(per_frame(cached.visual_features, frames) for _ in range(rounds))

    orb = best[ORB]
    print(f"\n### {env_id} ({len(frames)} frames, best of {rounds} rounds)\n")
    print(
        "| detector | cap | contrast | key points / frame | empty cells | detect + features "
        "| / orb | grid distances |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for case, featurizer in featurizers.items():
        counts = [len(points) for points, _ in detected[case]]
        empty = np.mean(
            [
                (featurizer.visual_features(f) == featurizer.empty_distance).mean()
                for f in frames[::4]
            ]
        )
        cap = case[1] if case[1] is not None else "none" if case[0] == "sift" else "500"
        contrast = case[2] if case[0] == "sift" else "-"
        print(
            f"| {case[0]} | {cap} | {contrast} | {np.mean(counts):.0f} | {empty:.0%} "
            f"| {best[case] * 1e3:.2f} ms | {best[case] / orb:.1f} "
            f"| {best_grid[case] * 1e6:.0f} us |"
        )
    print(
        f"\ncache hit (SIFT, cap 200): {hit * 1e6:.0f} us per frame, "
        f"{best[CASES[1]] / hit:.0f}x cheaper than detecting"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer frames and rounds")
    parser.add_argument("--threads", type=int, default=1, help="OpenCV threads (default 1)")
    args = parser.parse_args()
    cv2.setNumThreads(args.threads)
    n_frames, rounds = (12, 2) if args.quick else (40, 5)
    print(f"OpenCV {cv2.__version__}, {cv2.getNumThreads()} thread(s), 320x240 frames, k = 10")
    for env_id in ("geql/VisualGridWorld-v0", "geql/VisualHillClimbing-v0"):
        bench_task(env_id, n_frames, rounds)


if __name__ == "__main__":
    main()
