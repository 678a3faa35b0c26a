"""The paper's two visual tasks and the ``geql render`` / ``geql play`` commands, end to end."""

from __future__ import annotations

import gymnasium as gym
import imageio.v3 as iio
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import geql.envs  # noqa: F401  (registers the ids)
from geql.cli import main
from geql.envs.hill_climb import VisualHillClimbingEnv
from geql.envs.visual_grid import GOAL_CELL, VisualGridWorldEnv, goal_distance
from geql.envs.voxel.sim.physics import FORWARD, JUMP, JUMP_FORWARD, TURN_LEFT, TURN_RIGHT

SMALL = {"width": 64, "height": 48}


@pytest.fixture(scope="module")
def hill() -> VisualHillClimbingEnv:
    return VisualHillClimbingEnv(**SMALL)


# -- Visual Grid World ---------------------------------------------------------------------------


def test_optimal_return_is_the_alternating_walk():
    walk = [(1, 0), (1, 1), (2, 1), (2, 2), (3, 2), (3, 3), (4, 3), (4, 4), (5, 4), (5, 5)]
    expected = -sum(goal_distance(c) for c in walk)
    assert VisualGridWorldEnv.optimal_return() == pytest.approx(expected, abs=1e-9)
    assert expected == pytest.approx(-32.3869, abs=1e-4)
    # Shorter horizons that still reach the goal, or cannot, agree with the walk's first steps.
    assert VisualGridWorldEnv.optimal_return(horizon=3) == pytest.approx(
        -sum(goal_distance(c) for c in walk[:3])
    )


def test_grid_rewards_walls_and_termination():
    env = gym.make("geql/VisualGridWorld-v0", **SMALL)
    assert env.unwrapped.action_names == ("north", "east", "south", "west")
    obs, info = env.reset(seed=0)
    assert info["cell"] == (0, 0) and info["facing"] == 0
    assert obs["rgb"].shape == (48, 64, 3) and obs["occupancy"].shape == (36,)
    _, reward, terminated, _, info = env.step(2)  # south: into the wall
    assert info["cell"] == (0, 0) and reward == pytest.approx(-goal_distance((0, 0)))
    assert not terminated
    total = reward
    for action in [1, 0] * 5:
        _, reward, terminated, truncated, info = env.step(action)
        total += reward
        assert info["facing"] == 0  # never rotates
    assert terminated and not truncated and info["cell"] == GOAL_CELL and reward == 0.0
    assert total == pytest.approx(VisualGridWorldEnv.optimal_return() - goal_distance((0, 0)))


def test_grid_truncates_after_80_steps_and_views_differ_by_cell():
    env = gym.make("geql/VisualGridWorld-v0", **SMALL)
    first, _ = env.reset(seed=0)
    seen = {first["rgb"].tobytes()}
    steps, truncated = 0, False
    while not truncated:
        obs, _, terminated, truncated, info = env.step(3 if steps % 2 else 0)  # west/north
        assert not terminated
        seen.add(obs["rgb"].tobytes())
        steps += 1
    assert steps == 80 and info["cell"] == (0, 5)
    assert len(seen) == 6  # one distinct view per cell of the west column


def test_grid_occupancy_sees_the_wall():
    env = VisualGridWorldEnv(**SMALL)
    obs, _ = env.reset(seed=0)
    feet = obs["occupancy"].reshape(4, 3, 3)[1]
    assert feet.tolist() == [[1, 0, 0], [1, 0, 0], [1, 1, 1]]


def test_check_env_visual_grid():
    env = gym.make("geql/VisualGridWorld-v0", render_mode="rgb_array", **SMALL).unwrapped
    check_env(env, skip_render_check=False)


# -- Visual Hill Climbing ------------------------------------------------------------------------


def test_hill_rewards_follow_elevation(hill):
    obs, info = hill.reset(seed=3)
    assert info["position"] == hill.start and info["elevation"] in (0, 1)
    rng = np.random.default_rng(0)
    actions = rng.choice(
        [FORWARD, JUMP_FORWARD, TURN_LEFT, TURN_RIGHT, JUMP], size=60, p=[0.35, 0.35, 0.1, 0.1, 0.1]
    )
    z = info["position"][2]
    for action in actions:
        obs, reward, terminated, truncated, info = hill.step(int(action))
        new_z = info["position"][2]
        assert reward == pytest.approx((new_z - z) + (new_z - info["sea_level"]) / 1000)
        assert info["elevation"] == new_z - info["sea_level"]
        assert not terminated and not truncated
        if action in (TURN_LEFT, TURN_RIGHT, JUMP):
            assert new_z == z
        z = new_z
    assert obs["rgb"].dtype == np.uint8 and set(np.unique(obs["occupancy"])) <= {0, 1}


def test_hill_resets_are_reproducible_per_seed(hill):
    def episode(seed):
        obs, info = hill.reset(seed=seed)
        frames, infos = [obs["rgb"]], [info]
        for action in (FORWARD, TURN_RIGHT, JUMP_FORWARD, FORWARD):
            obs, _, _, _, info = hill.step(action)
            frames.append(obs["rgb"])
            infos.append(info)
        return np.stack(frames), infos, hill.unwrapped.world.herd.positions.copy()

    a, b, c = episode(11), episode(11), episode(12)
    assert np.array_equal(a[0], b[0]) and a[1] == b[1] and np.array_equal(a[2], b[2])
    assert a[1][0]["time_of_day"] != c[1][0]["time_of_day"]
    assert not np.array_equal(a[2], c[2])


def test_hill_switches_and_truncation():
    env = gym.make(
        "geql/VisualHillClimbing-v0", animals=False, day_night=False, weather=False, **SMALL
    )
    _, info = env.reset(seed=0)
    assert env.unwrapped.world.herd is None and info["time_of_day"] == 0.25
    for step in range(80):
        _, _, terminated, truncated, info = env.step(JUMP)
        assert not terminated and truncated == (step == 79)
    assert info["time_of_day"] == 0.25 and env.unwrapped.world.sky.rain == 0.0


def test_check_env_hill_climbing():
    env = gym.make("geql/VisualHillClimbing-v0", render_mode="rgb_array", **SMALL).unwrapped
    check_env(env, skip_render_check=False)


# -- CLI -----------------------------------------------------------------------------------------


def test_cli_render_writes_frame_and_map(tmp_path):
    frame, overview = tmp_path / "frame.png", tmp_path / "map.png"
    args = ["render", "hill-climbing", "--seed", "1", "--steps", "5", "--out", str(frame)]
    assert main([*args, "--map", str(overview), "--width", "64", "--height", "48"]) == 0
    assert iio.imread(frame).shape == (48, 64, 3)
    assert iio.imread(overview).shape == (512, 512, 3)
    assert (
        main(
            [
                "render",
                "geql/VisualGridWorld-v0",
                "--out",
                str(frame),
                "--width",
                "64",
                "--height",
                "48",
            ]
        )
        == 0
    )


def test_cli_play_records_a_gif_with_panel(tmp_path):
    gif = tmp_path / "play.gif"
    args = ["play", "visual-grid", "--agent", "random", "--episodes", "2", "--record", str(gif)]
    assert main([*args, "--fps", "8", "--width", "64", "--height", "48"]) == 0
    frames = iio.imread(gif, index=None)
    assert frames.ndim == 4 and frames.shape[1] == 48 and frames.shape[2] == 64 + 170
    assert frames.shape[0] >= 2 * 11  # two episodes of at least ten steps plus the first frame


def test_cli_user_errors_exit_2(tmp_path, capsys):
    out = str(tmp_path / "x.png")
    assert main(["render", "blackjack", "--out", out]) == 2
    assert main(["render", "visual-grid", "--world-seed", "3", "--out", out]) == 2
    assert main(["play", "visual-grid", "--record", str(tmp_path / "x.avi")]) == 2
    assert (
        main(
            [
                "play",
                "visual-grid",
                "--agent",
                str(tmp_path / "none.npz"),
                "--record",
                str(tmp_path / "x.gif"),
            ]
        )
        == 2
    )
    assert "geql: error:" in capsys.readouterr().err


def test_a_midnight_frame_keeps_a_third_of_the_noon_key_points() -> None:
    # The paper's pipeline must still see at night: Minecraft's night is dim but readable.
    from geql.vision import KeypointDetector
    from geql.vision.features import VisualParams

    params = VisualParams()
    detector = KeypointDetector(params.detector, params.vision_max_keypoints)
    for world_seed in (None, 1, 2):
        kwargs = {} if world_seed is None else {"world_seed": world_seed}
        env = gym.make("geql/VisualHillClimbing-v0", **kwargs)
        counts = {}
        for time_of_day in (0.25, 0.75):  # noon, midnight: the same view
            env.reset(seed=0)
            env.unwrapped.world.sky.time_of_day = time_of_day
            frame = env.unwrapped.camera.frame(env.unwrapped.world)
            counts[time_of_day] = len(detector.detect(frame)[0])
        assert counts[0.25] > 50 and counts[0.75] >= counts[0.25] / 3, (world_seed, counts)
        env.close()
