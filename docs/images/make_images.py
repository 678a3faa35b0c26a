"""Regenerate the pictures of the voxel world shown in the README and docs/voxel.md.

    python docs/images/make_images.py

Writes visual_grid_views.png (the agent's view from four cells), hill_climbing_sky.png (one view
at noon, sunset, midnight and in rain), hill_climbing_map.png and hill_climbing_random.gif (a
random episode with its side panel), all with the current renderer and default env settings.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import gymnasium as gym
import numpy as np

import geql  # noqa: F401  (registers the envs)
from geql.cli import main as geql_main
from geql.cli.voxel import annotate
from geql.envs.voxel.render.renderer import SkyLight

HERE = Path(__file__).resolve().parent


def _grid(frames: list[np.ndarray]) -> np.ndarray:
    top = np.hstack(frames[:2])
    bottom = np.hstack(frames[2:])
    return np.vstack([top, bottom])


def _save(name: str, rgb: np.ndarray) -> None:
    cv2.imwrite(str(HERE / name), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    print("wrote", HERE / name)


def grid_views() -> None:
    env = gym.make("geql/VisualGridWorld-v0", width=320, height=240).unwrapped
    frames = []
    for cell in [(0, 0), (3, 0), (3, 3), (4, 4)]:
        env.reset(seed=0)
        env.cell = cell
        env._place_agent()
        frame = env.camera.frame(env.world)
        frames.append(annotate(frame, [f"cell {cell}"])[:, : frame.shape[1]])
    _save("visual_grid_views.png", _grid(frames))


def sky_views() -> None:
    env = gym.make("geql/VisualHillClimbing-v0").unwrapped
    env.reset(seed=0)
    world = env.world
    frames = []
    for label, sky in [
        ("noon", SkyLight(time_of_day=0.25)),
        ("sunset", SkyLight(time_of_day=0.5)),
        ("midnight", SkyLight(time_of_day=0.75)),
        ("rain", SkyLight(time_of_day=0.3, rain=0.8, fog=0.3)),
    ]:
        agent = world.agent
        eye = np.array([agent.x + 0.5, agent.y + 0.5, agent.z + 1.6])
        renderer = env.camera.renderer
        frame = renderer.render(
            world.blocks, eye, agent.facing * np.pi / 2, 0.0, sky, world.creature_boxes()
        )
        frames.append(annotate(frame, [label])[:, : frame.shape[1]])
    _save("hill_climbing_sky.png", _grid(frames))


if __name__ == "__main__":
    grid_views()
    sky_views()
    geql_main(
        [
            "play",
            "hill-climbing",
            "--agent",
            "random",
            "--episodes",
            "1",
            "--seed",
            "3",
            "--record",
            str(HERE / "hill_climbing_random.gif"),
            "--fps",
            "8",
            "--width",
            "200",
            "--height",
            "150",
            "--map",
            str(HERE / "hill_climbing_map.png"),
        ]
    )
