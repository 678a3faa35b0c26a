"""``geql render`` and ``geql play``: look at the voxel envs and record episodes, for people.

Their examples are in ``register``, where ``--help`` shows them.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import cv2
import gymnasium as gym
import imageio.v3 as iio
import numpy as np

import geql
from geql.atomic import atomic_path, atomic_write_bytes, check_distinct_outputs, check_output_path
from geql.cli.help import with_examples
from geql.cli.types import bounded_float, bounded_int, seed_int
from geql.envs import SHORT_NAMES
from geql.envs.voxel.render.mapview import IMAGE_EXTENSIONS, save_map, top_down_map
from geql.errors import ConfigError, GeqlError

PANEL_WIDTH = 170


def _resolve_id(name: str) -> str:
    env_id = SHORT_NAMES.get(name, name)
    if env_id not in ("geql/VisualGridWorld-v0", "geql/VisualHillClimbing-v0"):
        raise ConfigError(
            f"{name!r} is not a voxel env; use visual-grid, hill-climbing or their full ids"
        )
    return env_id


def make_voxel_env(name: str, args: argparse.Namespace):
    """``gym.make`` a voxel env by short name or id, with the CLI's size and world options."""
    env_id = _resolve_id(name)
    kwargs: dict[str, Any] = {"render_mode": "rgb_array"}
    if args.width is not None:
        kwargs["width"] = args.width
    if args.height is not None:
        kwargs["height"] = args.height
    if args.world_seed is not None:
        if env_id != "geql/VisualHillClimbing-v0":
            raise ConfigError("--world-seed applies to hill-climbing only")
        kwargs["world_seed"] = args.world_seed
    return gym.make(env_id, **kwargs)


def _save_png(path: str | Path, rgb: np.ndarray) -> Path:
    return save_map(path, rgb)


MAX_FRAME_SIDE = 4096
# A recording keeps every frame in memory until it is encoded: 100 episodes of 80 steps at
# 320 x 240 are about 1.8 GB, so more than that is refused.
MAX_RECORDED_EPISODES = 100


def _check_frame_args(args: argparse.Namespace, output: str) -> None:
    """The frame size and the map's path, refused before any world is built.

    ``output`` is the option of the command's main file (``--out``, ``--record``), which the
    map may not overwrite.
    """
    for name in ("width", "height"):
        value = getattr(args, name)
        if value is not None and not 8 <= value <= MAX_FRAME_SIDE:
            raise ConfigError(f"--{name} must be between 8 and {MAX_FRAME_SIDE}, got {value}")
    if args.map is not None:
        check_output_path(args.map, "--map", IMAGE_EXTENSIONS)
        main_file = getattr(args, output.removeprefix("--"))
        check_distinct_outputs({output: main_file, "--map": args.map})


def _render(args: argparse.Namespace) -> int:
    check_output_path(args.out, "--out", IMAGE_EXTENSIONS)
    _check_frame_args(args, "--out")
    env = make_voxel_env(args.env, args)
    obs, info = env.reset(seed=args.seed)
    env.action_space.seed(args.seed)
    path = [info["position"]]
    for _ in range(args.steps):
        obs, _, terminated, truncated, info = env.step(env.action_space.sample())
        path.append(info["position"])
        if terminated or truncated:
            break
    written = _save_png(args.out, obs["rgb"])
    print(f"frame {written} at position {info['position']} facing {info['facing']}")
    if args.map is not None:
        world = env.unwrapped.world
        image = top_down_map(world.blocks, path, scale=4, creatures=world.creature_boxes())
        print(f"map {_save_png(args.map, image)}")
    env.close()
    return 0


def annotate(frame: np.ndarray, lines: list[str]) -> np.ndarray:
    """The frame with a dark side panel on its right holding one text line per entry."""
    height = frame.shape[0]
    panel = np.full((height, PANEL_WIDTH, 3), 24, dtype=np.uint8)
    scale = max(0.35, min(0.5, height / 480))
    step = max(min(int(28 * scale / 0.5), (height - 4) // max(len(lines), 1)), 10)
    for i, line in enumerate(lines):
        y = step * (i + 1)
        if y > height - 4:
            break
        cv2.putText(
            panel, line, (6, y), cv2.FONT_HERSHEY_SIMPLEX, scale, (235, 235, 235), 1, cv2.LINE_AA
        )
    return np.concatenate([frame, panel], axis=1)


def _policy(args: argparse.Namespace, env):
    if args.agent == "random":
        rng = np.random.default_rng(args.seed)
        return lambda obs: int(rng.integers(env.action_space.n))
    model = Path(args.agent)
    if not model.exists():
        raise GeqlError(f"agent file {model} does not exist (or use --agent random)")
    agent = geql.load(model, env=env)
    return lambda obs: agent.predict(obs)[0]


VIDEO_EXTENSIONS = (".gif", ".mp4")


def _write_video(path: Path, frames: list[np.ndarray], fps: float) -> None:
    """Encode ``frames`` to ``path`` atomically: a failure leaves the old file as it was."""
    if path.suffix.lower() == ".gif":
        data = iio.imwrite(
            "<bytes>", np.stack(frames), extension=".gif", duration=1000.0 / fps, loop=0
        )
        atomic_write_bytes(path, data)
        return
    h, w = frames[0].shape[:2]
    with atomic_path(path) as tmp:
        writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
        if not writer.isOpened():
            raise GeqlError(f"cannot write MP4 {path} (no codec); record a .gif instead")
        for frame in frames:
            writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        writer.release()


def _play(args: argparse.Namespace) -> int:
    record = check_output_path(args.record, "--record", VIDEO_EXTENSIONS)
    _check_frame_args(args, "--record")
    env = make_voxel_env(args.env, args)
    act = _policy(args, env)
    names = env.unwrapped.action_names
    frames: list[np.ndarray] = []
    paths = []
    for episode in range(args.episodes):
        obs, info = env.reset(seed=args.seed + episode)
        total, step, reward, action_name = 0.0, 0, 0.0, "-"
        terminated = truncated = False
        path = [info["position"]]
        while True:
            frames.append(
                annotate(
                    obs["rgb"],
                    [
                        f"episode {episode + 1}/{args.episodes}",
                        f"step {step}",
                        f"action {action_name}",
                        f"reward {reward:+.3f}",
                        f"return {total:+.2f}",
                        f"elevation {info['elevation']:+d}",
                        f"time {info['time_of_day']:.3f}",
                    ],
                )
            )
            if terminated or truncated:
                break
            action = act(obs)
            obs, reward, terminated, truncated, info = env.step(action)
            action_name = names[int(action)]
            total += float(reward)
            step += 1
            path.append(info["position"])
        paths.append(path)
        print(
            f"episode {episode + 1}: {step} steps, return {total:.3f}, "
            f"final elevation {info['elevation']}"
        )
    if args.video_scale != 1.0:  # the agent saw full frames; only the recording shrinks
        frames = [
            cv2.resize(
                f, None, fx=args.video_scale, fy=args.video_scale, interpolation=cv2.INTER_AREA
            )
            for f in frames
        ]
    _write_video(record, frames, args.fps)
    print(f"recorded {len(frames)} frames to {record}")
    if args.map is not None:
        world = env.unwrapped.world
        flat = [cell for path in paths for cell in path]
        print(f"map {_save_png(args.map, top_down_map(world.blocks, flat, scale=4))}")
    env.close()
    return 0


def _add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("env", help="visual-grid, hill-climbing, or a full env id")
    parser.add_argument("--seed", type=seed_int, default=0, help="reset seed (default 0)")
    parser.add_argument(
        "--world-seed", type=seed_int, default=None, help="terrain seed (hill-climbing)"
    )
    parser.add_argument("--width", type=int, default=None, help="frame width in pixels")
    parser.add_argument("--height", type=int, default=None, help="frame height in pixels")
    parser.add_argument("--map", default=None, help="also save a top-down map with the path (PNG)")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``render`` and ``play`` to the ``geql`` parser."""
    render = subparsers.add_parser(
        "render",
        help="save what the agent sees in a voxel env",
        description="Save the frame a voxel env shows its agent, after some random steps.",
        **with_examples(
            "geql render hill-climbing --seed 0 --steps 10 --out frame.png --map map.png",
            "geql render visual-grid --width 320 --height 240 --out grid.png",
        ),
    )
    _add_common(render)
    render.add_argument(
        "--steps", type=bounded_int(0, 1_000_000), default=0, help="random steps before the frame"
    )
    render.add_argument("--out", required=True, help="PNG file for the frame")
    render.set_defaults(handler=_render)

    play = subparsers.add_parser(
        "play",
        help="record voxel-env episodes to a GIF or MP4",
        description="Play voxel-env episodes with a random or a saved agent and record them.",
        **with_examples(
            "geql play visual-grid --agent random --episodes 2 --record episodes.gif --fps 4",
            "geql play hill-climbing --record hill.gif --video-scale 0.5 --map path.png",
        ),
    )
    _add_common(play)
    play.add_argument("--agent", default="random", help="'random' or a saved agent file (.npz)")
    play.add_argument(
        "--episodes",
        type=bounded_int(1, MAX_RECORDED_EPISODES),
        default=1,
        help="episodes to record",
    )
    play.add_argument("--record", required=True, help="output .gif or .mp4")
    play.add_argument(
        "--fps",
        type=bounded_float(0.1, 120.0),
        default=4.0,
        help="frames per second of the recording (0.1 to 120)",
    )
    play.add_argument(
        "--video-scale",
        type=bounded_float(0.1, 1.0),
        default=1.0,
        help="shrink the recorded frames by this factor (the agent still sees full frames)",
    )
    play.set_defaults(handler=_play)
