"""TensorBoard logging: learn(tensorboard_log=...), `geql train/run --tensorboard`, read back."""

from __future__ import annotations

import builtins
import subprocess
import sys

import numpy as np
import pytest

import geql
from geql.errors import ConfigError

accumulator = pytest.importorskip(
    "tensorboard.backend.event_processing.event_accumulator",
    reason="needs pip install -e '.[tensorboard]'",
)


def scalars(folder) -> dict[str, list[tuple[int, float]]]:
    events = accumulator.EventAccumulator(str(folder))
    events.Reload()
    return {
        tag: [(e.step, e.value) for e in events.Scalars(tag)] for tag in events.Tags()["scalars"]
    }


def test_learn_logs_every_episode_and_a_second_learn_continues_the_step_axis(tmp_path) -> None:
    agent = geql.make_agent("geql/Blackjack-v0", "booster", "iauu", seed=0)
    returns = agent.learn(25, tensorboard_log=tmp_path)
    logged = scalars(tmp_path / "booster-iauu_1")
    assert set(logged) == {
        "rollout/ep_return",
        "rollout/ep_length",
        "train/epsilon",
        "train/step_size",
        "train/trees",
        "train/target_refreshes",
    }
    steps = np.cumsum(agent.history_.lengths)
    assert [s for s, _ in logged["rollout/ep_return"]] == list(steps)
    np.testing.assert_allclose([v for _, v in logged["rollout/ep_return"]], returns)
    # epsilon_t = 0.4 / (1 + 0.04 t) per episode (geql's preset, floor 0.01)
    expected = [max(0.01, 0.4 / (1 + 0.04 * t)) for t in range(25)]
    np.testing.assert_allclose([v for _, v in logged["train/epsilon"]], expected, rtol=1e-6)
    trees = [v for _, v in logged["train/trees"]]
    assert trees == sorted(trees) and trees[-1] == agent.q_function.n_trees
    agent.learn(5, tensorboard_log=tmp_path)
    second = scalars(tmp_path / "booster-iauu_2")["rollout/ep_length"]
    assert len(second) == 5 and second[0][0] == steps[-1] + agent.history_.lengths[25]


def test_missing_tensorboard_is_a_config_error_before_learning(tmp_path, monkeypatch) -> None:
    real_import = builtins.__import__

    def no_tensorboard(name, *args, **kwargs):
        if name.startswith("tensorboard"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_tensorboard)
    agent = geql.make_agent("geql/Blackjack-v0", seed=0)
    with pytest.raises(ConfigError, match=r"pip install 'geql\[tensorboard\]'"):
        agent.learn(5, tensorboard_log=tmp_path)
    assert agent.episodes_done_ == 0 and not any(tmp_path.iterdir())


def test_cli_train_and_run_write_one_log_per_run_and_trial(tmp_path) -> None:
    board = tmp_path / "tb"
    train = [sys.executable, "-m", "geql", "train", "blackjack", "-n", "12"]
    done = subprocess.run([*train, "--tensorboard", str(board)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert len(scalars(board / "booster-uniform_1")["rollout/ep_return"]) == 12
    run = [sys.executable, "-m", "geql", "run", "nchain", "--scale", "quick", "--trials", "2"]
    run += ["--episodes", "3", "--no-progress", "--out", str(tmp_path / "results")]
    done = subprocess.run([*run, "--tensorboard", str(board)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    for trial in (0, 1):
        folder = board / "nchain-quick" / "rmax" / f"trial-{trial}"
        assert len(scalars(folder)["train/known_pairs"]) == 3
    # A file where the folder should be: one line, exit 2, nothing run.
    bad = subprocess.run([*train, "--tensorboard", __file__], capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "not a folder" in bad.stderr
