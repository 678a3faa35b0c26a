"""EvalCallback: periodic greedy evaluation during ``learn``, the best model kept on disk."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import geql
from geql.errors import ConfigError
from geql.evaluation import evaluate_greedy


def _agent(seed: int = 0):
    return geql.make_agent(gym.make("CartPole-v1"), "booster", "uniform", seed=seed)


def test_evaluates_at_the_first_episode_end_past_each_multiple(tmp_path) -> None:
    agent = _agent()
    best_path = tmp_path / "best.npz"
    callback = geql.EvalCallback(
        agent, gym.make("CartPole-v1"), eval_freq=1000, n_eval_episodes=3, seed=5,
        best_model_save_path=best_path,
    )  # fmt: skip
    agent.learn(total_timesteps=4000, callback=callback)
    ends = np.cumsum(agent.history_.lengths)
    steps = [e.steps for e in callback.evaluations]
    # One evaluation per multiple of 1,000 reached, each at the end of the first episode past it.
    assert len(steps) == ends[-1] // 1000
    for k, at in enumerate(steps, start=1):
        assert at == ends[np.searchsorted(ends, k * 1000)], (k, steps)
    assert all(e.episodes == 3 for e in callback.evaluations)
    means = [e.mean for e in callback.evaluations]
    assert callback.best is callback.evaluations[means.index(max(means))]  # the earliest best
    # The saved file is the agent as it was at its best evaluation: the same greedy play.
    restored = geql.load(best_path)
    again = evaluate_greedy(restored, gym.make("CartPole-v1"), 3, seed=5)
    assert again.mean() == callback.best.mean


def test_reward_threshold_stops_learning_and_a_continued_run_counts_on() -> None:
    agent = _agent()
    callback = geql.EvalCallback(
        agent, gym.make("CartPole-v1"), eval_freq=500, n_eval_episodes=2, reward_threshold=1.0
    )
    agent.learn(total_timesteps=20_000, callback=callback)
    assert len(callback.evaluations) == 1  # any greedy episode earns at least 1
    done = int(np.sum(agent.history_.lengths))
    assert 500 <= done < 1000
    # A callback made for a continued run evaluates at the next multiples, not from 0.
    later = geql.EvalCallback(agent, gym.make("CartPole-v1"), eval_freq=500, n_eval_episodes=1)
    agent.learn(total_timesteps=1200, callback=later)
    assert later.evaluations and all(e.steps > done for e in later.evaluations)
    assert later.evaluations[0].steps >= (done // 500 + 1) * 500


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"eval_freq": 0}, "eval_freq must be an integer >= 1"),
        ({"eval_freq": True}, "eval_freq must be an integer >= 1"),
        ({"n_eval_episodes": 2.5}, "n_eval_episodes must be an integer >= 1"),
        ({"reward_threshold": float("nan")}, "reward_threshold must be a finite number"),
        ({"reward_threshold": "high"}, "reward_threshold must be a finite number"),
        ({"best_model_save_path": "/nonexistent-folder/best.npz"}, "does not exist"),
    ],
)
def test_bad_settings_are_one_line_errors(kwargs, message) -> None:
    with pytest.raises(ConfigError, match=message):
        geql.EvalCallback(_agent(), gym.make("CartPole-v1"), **kwargs)


def test_verbose_prints_each_evaluation_and_marks_a_new_best(capsys) -> None:
    agent = _agent()
    callback = geql.EvalCallback(
        agent, gym.make("CartPole-v1"), eval_freq=500, n_eval_episodes=2, verbose=True
    )
    agent.learn(total_timesteps=1500, callback=callback)
    lines = [x for x in capsys.readouterr().out.splitlines() if x.startswith("eval at ")]
    assert len(lines) == len(callback.evaluations) >= 2
    assert lines[0].endswith("new best")  # the first evaluation is the best so far
    for line, evaluation in zip(lines, callback.evaluations, strict=True):
        assert line.startswith(f"eval at {evaluation.steps} steps: {evaluation.mean:.4f}")
