"""Policy selection by training returns: the rule, the booster's snapshots, the agent's plumbing."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import geql
import geql.agents.q_learning as q_learning
from geql.agents.selection import SelectedPolicy, _windows, select_episode
from geql.approximators.booster import BoostedQ
from geql.errors import ConfigError
from geql.evaluation import evaluate_greedy
from geql.transitions import Transitions

# -- the rule ---------------------------------------------------------------------------------


def test_windows_are_the_shortest_runs_of_enough_steps_and_two_episodes() -> None:
    starts, ends = _windows(np.array([3, 1, 1, 4, 2]), window_steps=4)
    # Ending after episode 1 (steps 3 + 1), 2 (1 + 1 is short: 3 + 1 + 1), 3 (4 alone is enough
    # but a window holds two episodes: 1 + 4), 4 (4 + 2).
    assert starts.tolist() == [0, 0, 2, 3]
    assert ends.tolist() == [2, 3, 4, 5]
    starts, ends = _windows(np.array([1, 1, 1]), window_steps=10)
    assert len(starts) == len(ends) == 0


def _rule(returns, lengths=None, eligible=None, steps=20, z=3.0) -> SelectedPolicy | None:
    returns = np.asarray(returns, dtype=float)
    lengths = np.full(len(returns), 10) if lengths is None else np.asarray(lengths)
    eligible = np.ones(len(returns), bool) if eligible is None else np.asarray(eligible)
    return select_episode(returns, lengths, eligible, steps, z)


def test_a_run_that_peaked_and_fell_goes_back_to_the_peak() -> None:
    # Windows of two 10-step episodes: the best is episodes 4-5 (mean 500), the last 8-9 (100).
    returns = [10, 50, 90, 300, 500, 500, 200, 120, 90, 110]
    chosen = _rule(returns)
    assert chosen is not None
    assert (chosen.first, chosen.episode, chosen.mean) == (4, 5, 500.0)
    assert (chosen.last_first, chosen.last_mean) == (8, 100.0)
    # Welch: the best window has no spread, the last one's standard error is sqrt(200 / 2).
    assert chosen.z == pytest.approx(40.0)
    assert _rule(returns, z=39.9) is not None and _rule(returns, z=40.1) is None
    flat = _rule([500, 500, 100, 100])  # neither window varies: any gap is ahead by any z
    assert flat is not None and flat.episode == 1 and flat.z == np.inf


def test_the_z_is_welchs_from_the_two_windows() -> None:
    rng = np.random.default_rng(0)
    returns = np.concatenate([rng.normal(0, 1, 20), rng.normal(5, 2, 5), rng.normal(0, 1, 5)])
    chosen = _rule(returns, steps=50)  # windows of five 10-step episodes
    assert chosen is not None
    best = returns[chosen.first : chosen.episode + 1]
    last = returns[chosen.last_first :]
    assert len(best) == len(last) == 5
    se = np.sqrt(best.var(ddof=1) / 5 + last.var(ddof=1) / 5)
    assert chosen.z == pytest.approx((best.mean() - last.mean()) / se, rel=1e-9)
    assert chosen.mean == pytest.approx(best.mean()) and chosen.last_mean == pytest.approx(
        last.mean()
    )
    assert _rule(returns, steps=50, z=chosen.z + 1e-6) is None  # not far enough ahead


def test_rising_noisy_and_short_runs_keep_the_final_model() -> None:
    assert _rule(np.arange(30.0)) is None  # still rising: the best window is the last
    rng = np.random.default_rng(1)
    hands = rng.choice([-1.0, 1.0], size=500)  # Blackjack-like: +-1 whatever the policy
    assert _rule(hands, lengths=np.ones(500, int), steps=40) is None
    assert _rule([5.0, 1.0, 1.0], steps=0) is None  # selection off
    assert _rule([5.0]) is None  # one episode: no window
    assert _rule([500, 500, 10, 10], steps=1000) is None  # no window holds enough steps
    with pytest.raises(ValueError, match="one entry per episode"):
        select_episode(np.zeros(3), np.ones(2, int), np.ones(3, bool), 5, 3.0)


def test_an_ineligible_end_is_skipped_for_the_next_best_window() -> None:
    returns = [10, 500, 500, 400, 400, 10, 12, 10, 11]
    eligible = np.ones(len(returns), bool)
    eligible[2] = False  # the best window (1-2) ends where two models played
    chosen = _rule(returns, eligible=eligible)
    assert chosen is not None and (chosen.first, chosen.episode) == (2, 3)  # mean 450
    assert _rule(returns, eligible=np.zeros(len(returns), bool)) is None


def test_a_fall_that_began_inside_the_best_window_keeps_the_last_policy_before_it() -> None:
    # MiniGrid's shape: a window of 20 steps holds ten 1-step episodes at the optimum; the
    # window ending at the first long, poor episode (10 steps, 0.4) is the best one (it no
    # longer reaches back to the exploring episode 0), but its own policy had begun to fall.
    returns = [0.0] + [1.0] * 10 + [0.4] + [0.0] * 6
    lengths = [10] + [1] * 10 + [10] + [10] * 6
    chosen = _rule(returns, lengths=lengths)
    assert chosen is not None and (chosen.first, chosen.mean) == (1, pytest.approx(10.4 / 11))
    assert chosen.episode == 10  # the latest whose own episode reached the window's mean
    # Nearer the best window's mean than the last one's: the window's own end is kept.
    returns[11] = 0.6
    assert _rule(returns, lengths=lengths).episode == 11
    # No policy of the window that reached its mean can still be acted with: the final model.
    returns[11] = 0.4
    eligible = np.ones(len(returns), bool)
    eligible[1:11] = False
    assert _rule(returns, lengths=lengths, eligible=eligible) is None


# -- the booster's snapshots --------------------------------------------------------------------


def _episodes(rng: np.random.Generator, n: int):
    for _ in range(n):
        k = int(rng.integers(2, 9))
        X = rng.normal(size=(k + 1, 2))
        done = np.zeros(k, bool)
        done[-1] = True
        yield Transitions(X[:-1], rng.integers(0, 2, k), rng.normal(size=k), X[1:], done)


@pytest.mark.parametrize(
    "settings",
    [{}, {"action_encoding": "shared"}, {"action_encoding": "feature"}, {"target_every": 3}],
)
def test_a_snapshot_acts_as_the_model_did_until_a_distillation(settings: dict) -> None:
    rng = np.random.default_rng(5)
    q = BoostedQ.build(2, 2, alpha0=0.3, alpha_decay=0.0, seed=1, max_trees=60,
                       min_transitions=40, steps_per_tree=3, **settings)  # fmt: skip
    probes = rng.normal(size=(5, 2))
    kept: list[tuple[int, list[np.ndarray]]] = []
    distilled = False
    for t, batch in enumerate(_episodes(rng, 40)):
        before = q.base_
        kept.append((q.snapshot(), [q.values_row(x).copy() for x in probes]))
        q.update(batch, t)
        if q.base_ is not before:  # a distillation: every earlier model is gone
            distilled = True
            assert not any(q.snapshot_valid(token) for token, _ in kept)
            kept.clear()
        for token, values in kept:
            assert q.snapshot_valid(token)
            for x, value in zip(probes, values, strict=True):
                np.testing.assert_array_equal(q.values_row_at(x, token), value)
    assert distilled and kept
    assert not q.snapshot_valid(q.snapshot() + 1)
    with pytest.raises(ValueError, match="no longer valid"):
        q.values_row_at(probes[0], q.snapshot() + 1)


def test_approximators_without_snapshots_refuse_selection() -> None:
    env = gym.make("geql/NChain-v0", max_episode_steps=20)
    with pytest.raises(ConfigError, match="selection_steps needs .* LinearQ keeps none"):
        geql.make_agent(env, "linear", seed=0, selection_steps=30)
    assert geql.make_agent(env, "linear", seed=0).q_function.snapshot() is None


# -- the agent ------------------------------------------------------------------------------------


def _chain_agent(**settings):
    env = gym.make("geql/NChain-v0", max_episode_steps=20)
    return geql.make_agent(env, "booster", seed=3, selection_steps=40, **settings)


def test_the_agent_acts_with_the_selected_snapshot_and_can_switch(monkeypatch, tmp_path) -> None:
    calls = {}

    def pick(returns, lengths, eligible, window_steps, z):
        calls.update(n=len(returns), window_steps=window_steps, z=z, eligible=eligible.copy())
        return SelectedPolicy(episode=4, first=3, mean=1.0, last_first=8, last_mean=0.0, z=9.0)

    monkeypatch.setattr(q_learning, "select_episode", pick)
    agent = _chain_agent(selection_z=2.5)
    seen = []
    agent.learn(episodes=10, callback=lambda record: seen.append(
        np.array_equal(agent.action_values(0), agent.q_function.values_row(agent.featurizer(0)))
    ))  # fmt: skip
    assert all(seen)  # while learning, predict acts with Q as it is
    assert calls["n"] == 10 and calls["window_steps"] == 40 and calls["z"] == 2.5
    assert calls["eligible"].all()  # 20-step episodes: one model played each
    token = agent._played_by[4]
    x = agent.featurizer(0)
    assert agent.selected_policy_.episode == 4
    np.testing.assert_array_equal(agent.action_values(0), agent.q_function.values_row_at(x, token))
    assert token < agent.q_function.snapshot()  # the selected model is an earlier one
    agent.use_policy("final")
    np.testing.assert_array_equal(agent.action_values(0), agent.q_function.values_row(x))
    agent.use_policy("selected")
    with pytest.raises(ValueError, match="'selected' or 'final'"):
        agent.use_policy("best")
    agent.save(tmp_path / "a.npz")
    loaded = geql.load(tmp_path / "a.npz")
    np.testing.assert_array_equal(loaded.action_values(0), agent.action_values(0))
    assert loaded.selected_policy_ == agent.selected_policy_
    loaded.use_policy("final")  # the loaded model is the whole final model too
    np.testing.assert_array_equal(loaded.action_values(0), agent.q_function.values_row(x))
    agent.use_policy("final")
    agent.save(tmp_path / "final.npz")
    final = geql.load(tmp_path / "final.npz")
    np.testing.assert_array_equal(final.action_values(0), agent.q_function.values_row(x))
    assert final.selected_policy_ is None


def test_segmented_episodes_are_not_eligible(monkeypatch) -> None:
    import geql.agents.base as base
    from geql.envs.chain import NChainEnv

    monkeypatch.setattr(base, "MAX_OVERRUN", 120)

    seen = {}

    def pick(returns, lengths, eligible, window_steps, z):
        seen["eligible"] = eligible.copy()
        return None

    monkeypatch.setattr(q_learning, "select_episode", pick)
    agent = geql.make_agent(NChainEnv(), "booster", seed=0, segment_steps=100,
                            selection_steps=50)  # fmt: skip
    agent.learn(total_timesteps=250)  # one endless episode, cut 120 steps past the budget
    assert seen["eligible"].tolist() == [False]
    assert agent.selected_policy_ is None


def test_selection_settings_are_checked() -> None:
    env = gym.make("CartPole-v1")
    with pytest.raises(ConfigError, match="selection_steps"):
        geql.make_agent(env, "booster", selection_steps=-1)
    with pytest.raises(ConfigError, match="selection_z"):
        geql.make_agent(env, "booster", selection_z=-0.5)


@pytest.mark.slow
def test_cartpole_past_its_peak_goes_back_to_a_better_policy() -> None:
    """CartPole-v1, seed 4, a round per 17 steps: the greedy policy peaks and falls by 30,000
    steps (117 over 20 greedy episodes); the policy that selection keeps holds it near 500."""
    agent = geql.make_agent(gym.make("CartPole-v1"), "booster", "uniform", seed=4,
                            steps_per_tree=17, selection_steps=2000)  # fmt: skip
    agent.learn(total_timesteps=30_000)
    assert agent.selected_policy_ is not None
    assert agent.selected_policy_.mean > agent.selected_policy_.last_mean + 200
    selected = evaluate_greedy(agent, gym.make("CartPole-v1"), 20, seed=1004).mean()
    agent.use_policy("final")
    final = evaluate_greedy(agent, gym.make("CartPole-v1"), 20, seed=1004).mean()
    assert selected > 450 and final < 200
