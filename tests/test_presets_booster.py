"""Presets, the booster's robust update (windows, rounds, n-step, targets, a bounded ensemble)
and Blackjack's exact policy value."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import geql
from geql import registry
from geql.api import choose
from geql.approximators.booster import BoostedQ, n_step_targets
from geql.envs.blackjack import BlackjackEnv, decision_regret, policy_value
from geql.errors import ConfigError
from geql.presets import GEQL, GEQL_V1, PAPER, preset
from geql.schedules import HarmonicSchedule
from geql.transitions import Transitions
from geql.trees._kernels import presort


def _batch(x, a, r, x2, done) -> Transitions:
    column = lambda v: np.array(v, dtype=np.float64).reshape(-1, 1)  # noqa: E731
    return Transitions(column(x), np.array(a), np.array(r, float), column(x2), np.array(done))


def test_paper_preset_is_algorithm_1_step_by_step() -> None:
    agent = geql.make_agent("geql/NChain-v0", "booster", "uniform", seed=0, preset="paper")
    config = agent.config
    assert config["preset"] == "paper"
    assert (config["gamma"], config["epsilon0"], config["alpha0"]) == (0.95, 0.4, 0.15)
    epsilon = agent.explorer.epsilon
    assert [epsilon(t) for t in (0, 1, 25)] == [0.4, 0.4 / 1.04, 0.2]
    # A 1-feature Q-function built from the same preset, fed two hand-made episodes.
    q = BoostedQ.build(
        2,
        1,
        gamma=config["gamma"],
        alpha0=config["alpha0"],
        alpha_decay=config["alpha_decay"],
        alpha_min=config["alpha_min"],
        max_depth=config["max_depth"],
        window=config["window"],
        min_transitions=config["min_transitions"],
        steps_per_tree=config["steps_per_tree"],
    )
    # Episode 1 (t = 0, alpha 0.15), Q = 0: the residuals are the rewards. Action 0's tree splits
    # x=0 (residual 1) from x=1 (residual 0); action 1's tree is the constant 0.
    q.update(_batch([0, 1, 2], [0, 0, 1], [1, 0, 0], [1, 2, 2], [False, False, True]), t=0)
    grid = np.array([[0.0], [1.0], [2.0]])
    np.testing.assert_allclose(q.values(grid), [[0.15, 0], [0, 0], [0, 0]])
    # Episode 2 (t = 1, alpha 0.15 / 1.04) fits only its own two transitions (episode 1 is gone):
    # x=1, a=0: 0 + 0.95 * max_a Q(0, a) - Q(1, 0) = 0.1425; x=0, a=1 (terminal): 1 - 0 = 1.
    q.update(_batch([1, 0], [0, 1], [0, 1], [0, 2], [False, True]), t=1)
    a1 = 0.15 / 1.04
    expected = [[0.15 + 0.1425 * a1, a1], [0.1425 * a1, a1], [0.1425 * a1, a1]]
    np.testing.assert_allclose(q.values(grid), expected)
    assert q.n_trees == 4


# Every registered preset, public and archived, by name: the registry's table is the one list.
PRESETS = {name: preset(name) for name in registry.names("preset") + registry.archived("preset")}


def test_presets_are_complete_and_overridable() -> None:
    assert registry.names("preset") == ("geql", "paper", "geql-long-horizon", "geql-long-run")
    assert registry.archived("preset") == ("geql-v1", "geql-v2", "geql-v3", "geql-v4")
    assert set(PAPER) == set(GEQL_V1) <= set(geql.DEFAULTS)
    for name, bundle in PRESETS.items():
        plain = {k for k in bundle if "." not in k}
        assert plain == set(PAPER), name
        for key in set(bundle) - plain:  # "<method>.<name>": a parameter that method takes
            method, param = key.split(".", 1)
            assert param in choose(method, "uniform").accepted(), key
    agent = geql.make_agent("geql/Blackjack-v0", seed=0)
    assert agent.config["preset"] == "geql" and agent.config["gamma"] == GEQL["gamma"]
    agent = geql.make_agent("geql/Blackjack-v0", seed=0, preset="paper", alpha0=0.5)
    assert agent.config["alpha0"] == 0.5 and agent.config["alpha_decay"] == 0.04
    # The booster's own step size under geql's defaults; the other approximators keep theirs.
    booster = geql.make_agent("CartPole-v1", "booster", seed=0)
    linear = geql.make_agent("CartPole-v1", "linear", seed=0)
    assert booster.config["alpha0"] == GEQL["booster.alpha0"] == 0.2
    assert linear.config["alpha0"] == GEQL["alpha0"] == 0.1
    assert booster.config["target_every"] == 20
    assert geql.make_agent("CartPole-v1", "booster", seed=0, alpha0=0.3).config["alpha0"] == 0.3
    v1 = geql.make_agent("CartPole-v1", "booster", seed=0, preset="geql-v1")
    assert (v1.config["alpha0"], v1.config["target_every"]) == (0.1, 0)
    # The L2-penalized leaves are the booster's alone (linear has no leaves); geql-v2 lacks them.
    assert booster.config["l2_regularization"] == GEQL["booster.l2_regularization"] == 10.0
    assert booster.q_function.l2 == 10.0 and "l2_regularization" not in linear.config
    v2 = geql.make_agent("CartPole-v1", "booster", seed=0, preset="geql-v2")
    assert (v2.config["l2_regularization"], v2.config["target_every"]) == (0.0, 20)
    # A round per 35 steps is the current defaults' alone; geql-v3 keeps one per 50.
    assert booster.config["steps_per_tree"] == GEQL["steps_per_tree"] == 35
    v3 = geql.make_agent("CartPole-v1", "booster", seed=0, preset="geql-v3")
    assert (v3.config["steps_per_tree"], v3.config["l2_regularization"]) == (50, 10.0)
    # Policy selection is the booster's alone (it keeps snapshots); geql-v4 lacks it.
    assert booster.config["selection_steps"] == GEQL["booster.selection_steps"] == 2000
    assert booster.selection_steps == 2000 and linear.config["selection_steps"] == 0
    v4 = geql.make_agent("CartPole-v1", "booster", seed=0, preset="geql-v4")
    assert (v4.config["selection_steps"], v4.config["steps_per_tree"]) == (0, 35)
    # The long-horizon preset: the defaults with twice the rounds per step and gamma 0.995.
    long = geql.make_agent("CartPole-v1", "booster", seed=0, preset="geql-long-horizon")
    assert (long.config["steps_per_tree"], long.config["gamma"]) == (17, 0.995)
    assert {k: v for k, v in long.config.items() if k not in ("steps_per_tree", "gamma")} == {
        k: v for k, v in booster.config.items() if k not in ("steps_per_tree", "gamma", "preset")
    } | {"preset": "geql-long-horizon"}
    # The long-run preset: the defaults with twice the rounds per step and persistent advantage
    # learning, the booster's alone (linear Q has no frozen target whose gaps it would stretch).
    run = geql.make_agent("CartPole-v1", "booster", seed=0, preset="geql-long-run")
    changed = {"steps_per_tree": 17, "advantage_learning": 0.9, "persistent_advantage": True}
    assert {k: run.config[k] for k in changed} == changed
    assert {k: v for k, v in run.config.items() if k not in changed} == {
        k: v for k, v in booster.config.items() if k not in (*changed, "preset")
    } | {"preset": "geql-long-run"}
    assert run.q_function.params.persistent_advantage
    assert run.q_function.params.advantage_learning == 0.9
    linear_run = geql.make_agent("CartPole-v1", "linear", seed=0, preset="geql-long-run")
    assert "advantage_learning" not in linear_run.config
    with pytest.raises(ConfigError, match="unknown preset 'fast'"):
        geql.make_agent("geql/Blackjack-v0", preset="fast")
    with pytest.raises(ConfigError, match="unknown preset"):
        preset("Paper")


def test_each_flat_preset_equals_what_its_layered_definition_resolved_to() -> None:
    # tests/data/presets_layered.json holds every preset as the layered definitions (GEQL = V4 |
    # ..., V4 = V3 | ...) of commit 01d7657 resolved it: the flat tables are the same bundles,
    # key for key and in the same order (the presets themselves are listed in another order
    # now: the public ones first, the default first). An archived preset loads the same bundle
    # by its bare name and as "archive:<name>".
    layered = json.loads((Path(__file__).parent / "data" / "presets_layered.json").read_text())
    assert sorted(PRESETS) == sorted(layered)
    for name, bundle in layered.items():
        assert list(PRESETS[name].items()) == list(bundle.items()), name
    for name in registry.archived("preset"):
        assert list(preset(f"archive:{name}").items()) == list(layered[name].items()), name


def test_schedule_floor_and_constant() -> None:
    schedule = HarmonicSchedule(0.4, 0.04, 0.01)
    assert schedule(0) == 0.4 and schedule(10_000) == 0.01
    assert HarmonicSchedule(0.1, 0.0)(10**6) == 0.1
    with pytest.raises(ValueError, match="minimum"):
        HarmonicSchedule(0.1, 0.0, 0.2)
    with pytest.raises(ValueError, match="finite"):
        HarmonicSchedule(float("nan"))


def test_n_step_targets_by_hand() -> None:
    # Two episodes in one buffer: rows 0-3 (the last terminal), then rows 4-5 (cut by a limit).
    data = _batch([0, 1, 2, 3, 4, 5], [0, 1, 0, 0, 1, 1], [1, 2, 3, 4, 5, 6], [1, 2, 3, 4, 5, 6],
                  [0, 0, 0, 1, 0, 0])  # fmt: skip
    left = np.array([3, 2, 1, 0, 1, 0], float)
    next_value = np.array([10, 20, 30, 40, 50, 60], float)
    greedy = np.array([1, 1, 0, 0, 1, 0])  # a_1, a_3 and a_5 were greedy; a_2 was not
    targets = n_step_targets(data, left, greedy, next_value, 0.5, 3)
    expected = [
        1 + 0.5 * 2 + 0.25 * 20,  # row 0 follows a_1 (greedy), stops before a_2 (not greedy)
        2 + 0.5 * 20,  # row 1: a_2 = 0 is not the greedy action at x2_1 (1): one step
        3 + 0.5 * 4,  # row 2 reaches the terminal row 3: no bootstrap
        4,
        5 + 0.5 * 6 + 0.25 * 60,  # row 4 follows a_5 to the episode's end, then bootstraps
        6 + 0.5 * 60,
    ]
    np.testing.assert_allclose(targets, expected)
    one_step = n_step_targets(data, left, greedy, next_value, 0.5, 1)
    np.testing.assert_allclose(one_step, data.R + 0.5 * np.where(data.terminated, 0, next_value))


def test_min_transitions_and_rounds_per_steps() -> None:
    q = BoostedQ.build(1, 1, gamma=0.0, alpha0=1.0, alpha_decay=0.0, min_transitions=3)
    for x, r in ((0.0, 1.0), (1.0, 2.0), (2.0, 3.0)):
        q.update(_batch([x], [0], [r], [x], [True]), t=0)
    # The third tree saw all three hands (>= 3 transitions) and fit them exactly.
    np.testing.assert_allclose(q.values(np.array([[0.0], [1.0], [2.0]]))[:, 0], [1, 2, 3])
    q = BoostedQ.build(1, 1, alpha0=0.1, alpha_decay=0.0, steps_per_tree=4)
    q.update(_batch(range(10), [0] * 10, [1] * 10, range(1, 11), [False] * 10), t=0)
    assert q.n_trees == 3  # ceil(10 / 4) rounds of one tree


@pytest.mark.parametrize(
    "settings",
    [
        {},
        {"target_every": 2},
        {"target_every": 3, "double_q": True, "n_step": 3},
        {"batch_size": 20, "min_transitions": 60},
        {"max_trees": 40, "min_transitions": 50, "steps_per_tree": 5},
        {"action_encoding": "feature", "min_transitions": 30},
        {"action_encoding": "shared", "min_transitions": 30, "max_trees": 60},
        {"action_encoding": "shared", "min_transitions": 30, "max_bins": 16},
        {"action_encoding": "feature", "min_transitions": 30, "max_bins": 8},
        {"max_bins": 256, "batch_size": 20, "min_transitions": 60, "steps_per_tree": 4},
        # A frozen target across distillations (geql's defaults in a long run).
        {"target_every": 4, "max_trees": 40, "min_transitions": 50, "steps_per_tree": 5},
        {"action_encoding": "shared", "min_transitions": 30, "l2_regularization": 5.0},
        {"action_encoding": "shared", "max_bins": 16, "l2_regularization": 2.0},
        {"action_encoding": "shared", "min_transitions": 30, "huber_quantile": 0.8},
        {"huber_quantile": 0.7, "batch_size": 20, "min_transitions": 60},
    ],
)
def test_cached_values_match_the_model(settings: dict) -> None:
    rng = np.random.default_rng(3)
    q = BoostedQ.build(2, 2, alpha0=0.3, alpha_decay=0.0, seed=1, **settings)
    for t in range(30):
        n = int(rng.integers(1, 12))
        X = rng.normal(size=(n + 1, 2))
        done = np.zeros(n, bool)
        done[-1] = rng.random() < 0.5
        batch = Transitions(X[:-1], rng.integers(0, 2, n), rng.normal(size=n), X[1:], done)
        q.update(batch, t)
        np.testing.assert_allclose(q._cache.Q, q.values(q._data.X), atol=1e-9)
        np.testing.assert_allclose(q._cache.Q2, q.values(q._data.X2), atol=1e-9)
        # Within an episode Q2 is the next row's Q to the last bit (it moves by what Q moves by).
        following = np.flatnonzero(q._cache.follows)
        assert len(following) + len(q._cache.lone_next) == len(q._data)
        np.testing.assert_array_equal(q._cache.Q2[following], q._cache.Q[following + 1])
        # The frozen target: the distilled part and the ensemble's first trees.
        target = q._values_of(q._data.X2, 0, q.target.trees, True) + q._base_values(q._data.X2)
        np.testing.assert_allclose(q._cache.T2, target, atol=1e-9)
        if (
            q._fit_rows.order is not None
        ):  # the slid sort is the buffer's sort, and so are the groups'
            np.testing.assert_array_equal(q._fit_rows.order, presort(q._data.X))
            for _, _rows, X, order in q._fit_rows.groups(q._data, np.arange(len(q._data))):
                np.testing.assert_array_equal(order, presort(X))
    if settings.get("max_trees"):
        assert q.base_ is not None and q.n_trees < settings["max_trees"]


@pytest.mark.parametrize("encoding", ["per_action", "shared"])
@pytest.mark.parametrize("quantile", [0.0, 0.5])
def test_huber_quantile_clips_the_residuals_each_tree_fits(encoding: str, quantile: float) -> None:
    """From Q = 0 with gamma 0 the residuals are the rewards; the Huber clip caps them at the
    quantile of their sizes (here the median, 10) and a tree that fits three states exactly,
    added with step size 1, moves Q to the capped rewards."""
    q = BoostedQ.build(2, 1, gamma=0.0, alpha0=1.0, alpha_decay=0.0, action_encoding=encoding,
                 huber_quantile=quantile)  # fmt: skip
    q.update(_batch([0, 1, 2], [0] * 3, [1, 10, -20], [0, 1, 2], [True] * 3), t=0)
    expected = [1, 10, -10] if quantile else [1, 10, -20]
    values = q.values(np.array([[0.0], [1.0], [2.0]]))
    np.testing.assert_allclose(values[:, 0], expected)


def test_slid_sort_equals_a_fresh_stable_sort_with_many_ties() -> None:
    rng = np.random.default_rng(8)
    q = BoostedQ.build(3, 2, alpha0=0.3, alpha_decay=0.0, min_transitions=40, seed=2)
    for t in range(60):
        n = int(rng.integers(1, 15))
        X = rng.integers(0, 4, size=(n + 1, 2)).astype(float)  # four values: ties everywhere
        X[rng.random(n + 1) < 0.2] = -0.0  # and -0.0, which sorts equal to 0.0
        done = np.zeros(n, bool)
        batch = Transitions(X[:-1], rng.integers(0, 3, n), rng.normal(size=n), X[1:], done)
        q.update(batch, t)
        np.testing.assert_array_equal(q._fit_rows.order, presort(q._data.X))


def test_capped_ensemble_stays_bounded_and_saves(tmp_path) -> None:
    env = gym.make("geql/Blackjack-v0")
    agent = geql.make_agent(env, "booster", "uniform", seed=0, max_trees=60, min_transitions=50)
    agent.learn(200)
    assert agent.q_function.n_trees < 60 and agent.q_function.base_ is not None
    assert agent.q_function.trees_fitted_ > 200
    x = np.array([15.0, 10.0, 0.0])
    before = agent.q_function.values_row(x)
    np.testing.assert_allclose(before, agent.q_function.values(x[None, :])[0])
    agent.save(tmp_path / "capped.npz")
    again = geql.load(tmp_path / "capped.npz", env)
    np.testing.assert_array_equal(again.q_function.values_row(x), before)
    assert again.config["preset"] == "geql" and again.q_function.base_ is not None
    again.learn(5)  # training goes on after loading


def test_bad_booster_settings_are_config_errors() -> None:
    with pytest.raises(ConfigError, match="double_q"):
        BoostedQ.build(2, 1, double_q=True)
    with pytest.raises(ConfigError, match="max_trees"):
        BoostedQ.build(2, 1, max_trees=3)
    with pytest.raises(ConfigError, match="n_step"):
        BoostedQ.build(2, 1, n_step=0)
    for bad in (-1.0, float("nan")):
        with pytest.raises(ConfigError, match="l2_regularization"):
            BoostedQ.build(2, 1, l2_regularization=bad)
    with pytest.raises(ConfigError, match="max_bins"):
        geql.make_agent("geql/Blackjack-v0", max_bins=1)
    with pytest.raises(ConfigError, match="max_bins"):
        geql.make_agent("geql/Blackjack-v0", max_bins=4097)
    with pytest.raises(ConfigError, match="steps_per_tree must be an integer"):
        geql.make_agent("geql/Blackjack-v0", steps_per_tree=2.5)
    with pytest.raises(ConfigError, match="epsilon_min .* must not exceed epsilon0"):
        geql.make_agent("geql/Blackjack-v0", epsilon_min=0.9)
    # Retired settings (issue 34) are refused by name, as any unknown one.
    with pytest.raises(ConfigError, match="target_tolerance"):
        geql.make_agent("geql/Blackjack-v0", target_tolerance=1.0)
    with pytest.raises(ConfigError, match="balance_rounds"):
        geql.make_agent("geql/Blackjack-v0", balance_rounds="yes")


def test_blackjack_exact_values() -> None:
    assert policy_value("optimal") == pytest.approx(-0.04311, abs=1e-5)
    assert policy_value(lambda obs: 0) == pytest.approx(-0.18292, abs=1e-5)
    # Monte Carlo of "hit below 17" agrees within four standard errors.
    env = BlackjackEnv()
    env.reset(seed=5)
    returns = []
    for _ in range(40_000):
        obs, _ = env.reset()
        done, total = False, 0.0
        while not done:
            obs, reward, done, _, _ = env.step(int(obs[0] < 17))
            total += reward
        returns.append(total)
    se = np.std(returns) / np.sqrt(len(returns))
    assert abs(np.mean(returns) - policy_value(lambda obs: int(obs[0] < 17))) < 4 * se


def test_blackjack_decision_regret_splits_the_gap_to_the_optimum() -> None:
    table = np.random.default_rng(3).integers(0, 2, size=(32, 11, 2))
    policies = {
        "always stick": lambda obs: 0,
        "always hit": lambda obs: 1,
        "hit below 17": lambda obs: int(obs[0] < 17),
        "a random table": lambda obs: int(table[obs]),
    }
    best = policy_value("optimal")
    for name, policy in policies.items():
        regret = decision_regret(policy)
        assert min(regret.values()) >= 0.0, name
        # The performance difference lemma: the per-decision regrets add up to the whole gap.
        assert sum(regret.values()) == pytest.approx(best - policy_value(policy), abs=1e-12), name
    optimal = decision_regret("optimal")
    assert len(optimal) > 200 and max(optimal.values()) == 0.0
    # Sticking below 12 can never be right (a hit cannot bust): every such decision costs.
    low = {obs: r for obs, r in decision_regret(lambda obs: 0).items() if obs[0] < 12}
    assert len(low) == 8 * 10 and min(low.values()) > 0.0
    # Hitting a hard 21 busts and reaches no other decision: a policy that differs from another
    # only there differs in regret only there, by the whole of its loss in value.
    reference = lambda obs: int(obs[0] < 17)  # noqa: E731
    policy = lambda obs: int(obs[0] < 17 or obs[0] == 21 and not obs[2])  # noqa: E731
    regret, before = decision_regret(policy), decision_regret(reference)
    changed = {obs for obs in regret if regret[obs] != before[obs]}
    assert changed and all(obs[0] == 21 and obs[2] == 0 for obs in changed)
    loss = sum(regret[obs] - before[obs] for obs in changed)
    assert loss == pytest.approx(policy_value(reference) - policy_value(policy), abs=1e-12)


def test_blackjack_natural_is_not_learned(monkeypatch: pytest.MonkeyPatch) -> None:
    env = BlackjackEnv()
    cards = iter([1, 10, 5, 6])  # the player's natural, then the dealer's 5 and 6
    monkeypatch.setattr(env, "_draw_card", lambda: next(cards))
    env.reset(seed=0)
    _, reward, terminated, _, info = env.step(1)
    assert (reward, terminated, info) == (1.0, True, {"action_ignored": True})
    agent = geql.make_agent(env, "booster", "uniform", seed=0, preset="paper")
    cards = iter([1, 10, 5, 6])
    returns = agent.learn(1)
    assert returns.tolist() == [1.0] and agent.history_.lengths == [1]
    assert agent.q_function.n_trees == 0  # the forced transition was not trained on


def test_cli_train_with_preset() -> None:
    run = [sys.executable, "-m", "geql", "train", "blackjack", "-n", "20", "--preset"]
    done = subprocess.run(run + ["paper"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and "preset paper" in done.stdout
    bad = subprocess.run(run + ["fastest"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "unknown preset 'fastest'" in bad.stderr
    assert len(bad.stderr.splitlines()) == 1 and "geql-v" not in bad.stderr  # archived: unoffered
    negative = subprocess.run(
        [sys.executable, "-m", "geql", "train", "blackjack", "-n", "-3"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert negative.returncode == 2 and "must be >= 1, got -3" in negative.stderr


@pytest.mark.parametrize("env_id,episodes", [("CartPole-v1", 60), ("geql/Blackjack-v0", 300)])
@pytest.mark.parametrize("max_bins", [None, 0])
def test_default_booster_is_invariant_to_the_reward_scale(
    env_id: str, episodes: int, max_bins: int | None
) -> None:
    """A constant step and least-squares trees: scaling rewards by 8 (a power of two, so the
    arithmetic is exact) scales every tree and changes no decision, with histogram splits (the
    default) or exact ones."""
    from gymnasium.wrappers import TransformReward

    settings = {} if max_bins is None else {"max_bins": max_bins}
    plain = geql.make_agent(gym.make(env_id), seed=3, **settings)
    scaled = geql.make_agent(
        TransformReward(gym.make(env_id), lambda r: 8.0 * r), seed=3, **settings
    )
    returns = plain.learn(episodes)
    assert np.array_equal(8.0 * returns, scaled.learn(episodes))
    assert plain.history_.lengths == scaled.history_.lengths


def test_target_period_warms_up_from_one_round() -> None:
    q = BoostedQ.build(2, 1, target_every=20, target_warmup=400)
    periods = {}
    for rounds in (0, 1, 20, 200, 399, 400, 5000):
        q.target.rounds = rounds
        periods[rounds] = q.target.period()
    assert periods == {0: 1, 1: 1, 20: 1, 200: 10, 399: 20, 400: 20, 5000: 20}
    assert BoostedQ.build(2, 1, target_every=20).target.period() == 20
    # Refreshed once per round at first: the first updates bootstrap from the latest Q.
    q = BoostedQ.build(2, 1, alpha0=0.3, alpha_decay=0.0, target_every=20, target_warmup=400)
    q.update(_batch([0, 1], [0, 1], [1, 0], [1, 2], [False, True]), t=0)
    assert q.target.trees == q.n_trees and q.target.refreshed_at == 1


def test_target_refreshes_count_the_backups_and_bound_the_values_horizon() -> None:
    # A chain of reward 1 per step that never ends, one round per step, a target refreshed
    # every 5 rounds: after k refreshes the values span at most k + 1 steps ahead.
    gamma = 0.9
    q = BoostedQ.build(1, 1, gamma=gamma, alpha0=1.0, alpha_decay=0.0, steps_per_tree=1,
                 target_every=5)  # fmt: skip
    assert "target_refreshes" in q.scalars(0)
    for _ in range(6):
        q.update(_batch([0, 0], [0, 0], [1, 1], [0, 0], [False, False]), t=0)
    assert q.target.rounds == 12 and q.target_refreshes_ == 2
    assert q.scalars(0)["target_refreshes"] == 2.0
    bound = (1 - gamma ** (q.target_refreshes_ + 1)) / (1 - gamma)
    assert q.values_row(np.zeros(1))[0] == pytest.approx(bound)  # exact fits: at the bound
    assert bound < 1 / (1 - gamma) - 7  # far below the true value, 10
    # Without a frozen target there is nothing to count.
    assert "target_refreshes" not in BoostedQ.build(1, 1).scalars(0)


@pytest.mark.parametrize("target_every", [0, 5])
def test_advantage_learning_keeps_the_greedy_values_and_stretches_the_gaps(
    target_every: int,
) -> None:
    # Two states (feature 0 and 1), two actions. At 0: action 0 pays 1 and ends, action 1 pays
    # 0 and moves to 1. At 1: action 0 pays 2, action 1 pays 0, both end. Q*: Q(0) = (1, 1.8),
    # Q(1) = (2, 0), gaps 0.8 and 2. Every episode holds the four transitions, so each depth-2
    # per-action tree fits its two rows exactly and the update converges to the operator's fixed
    # point: Q-learning's Q*, or with advantage learning beta the same greedy values and each
    # gap stretched 1 / (1 - beta) times.
    gamma = 0.9
    batch = _batch([0, 0, 1, 1], [0, 1, 0, 1], [1, 0, 2, 0], [0, 1, 1, 1],
                   [True, False, True, True])  # fmt: skip

    def fixed_point(beta: float) -> np.ndarray:
        q = BoostedQ.build(2, 1, gamma=gamma, alpha0=0.5, alpha_decay=0.0,
                     target_every=target_every, advantage_learning=beta)  # fmt: skip
        for t in range(400):
            q.update(batch, t)
        return q.values(np.array([[0.0], [1.0]]))

    np.testing.assert_allclose(fixed_point(0.0), [[1.0, 1.8], [2.0, 0.0]], atol=1e-9)
    np.testing.assert_allclose(fixed_point(0.5), [[0.2, 1.8], [2.0, -2.0]], atol=1e-9)
    np.testing.assert_allclose(fixed_point(0.75), [[-1.4, 1.8], [2.0, -6.0]], atol=1e-9)


@pytest.mark.parametrize("target_every", [0, 5])
def test_persistent_advantage_learning_stops_at_what_keeping_the_action_earns(
    target_every: int,
) -> None:
    # Persistent advantage learning: no target below r + gamma T(s', a). In the task above both
    # non-greedy actions end the episode, so keeping them earns their reward exactly and the
    # fixed point is Q* whatever beta; where the non-greedy action loops back (one state: action
    # 0 pays 0 and stays, action 1 pays 1 and ends; Q* = (0.9, 1)), repeating it earns
    # 0.9 * Q(0, 0), less than the advantage-learning target, which therefore stands:
    # 1 - 0.1 / (1 - beta).
    def fixed_point(batch: Transitions, beta: float, states: list[float]) -> np.ndarray:
        q = BoostedQ.build(2, 1, gamma=0.9, alpha0=0.5, alpha_decay=0.0, target_every=target_every,
                     advantage_learning=beta, persistent_advantage=True)  # fmt: skip
        for t in range(400):
            q.update(batch, t)
        return q.values(np.array(states).reshape(-1, 1))

    ends = _batch([0, 0, 1, 1], [0, 1, 0, 1], [1, 0, 2, 0], [0, 1, 1, 1], [True, False, True, True])
    for beta in (0.5, 0.9):
        np.testing.assert_allclose(
            fixed_point(ends, beta, [0, 1]), [[1.0, 1.8], [2.0, 0.0]], atol=1e-9
        )
    loops = _batch([0, 0], [0, 1], [0, 1], [0, 0], [False, True])
    np.testing.assert_allclose(fixed_point(loops, 0.5, [0]), [[0.8, 1.0]], atol=1e-9)


@pytest.mark.parametrize("beta", [-0.1, 1.0, 1.5, True])
def test_advantage_learning_outside_zero_to_one_is_a_config_error(beta: object) -> None:
    with pytest.raises(ConfigError, match="advantage_learning"):
        BoostedQ.build(2, 1, advantage_learning=beta)
    with pytest.raises(ConfigError, match="advantage_learning"):
        geql.make_agent("CartPole-v1", "booster", seed=0, advantage_learning=beta)


@pytest.mark.parametrize(
    "settings", [{}, {"advantage_learning": 0.0}, {"advantage_learning": 0.5, "n_step": 2}]
)
def test_persistent_advantage_without_advantage_learning_is_a_config_error(settings) -> None:
    message = "persistent_advantage needs advantage_learning > 0 and n_step = 1"
    with pytest.raises(ConfigError, match=message):
        BoostedQ.build(2, 1, persistent_advantage=True, **settings)
    with pytest.raises(ConfigError, match=message):
        geql.make_agent("CartPole-v1", "booster", seed=0, persistent_advantage=True, **settings)


def test_row_max_and_argmax_are_numpys_with_ties_to_the_first_action() -> None:
    from geql.transitions import row_argmax, row_max

    values = np.random.default_rng(0).integers(0, 3, size=(500, 4)).astype(float)  # many ties
    np.testing.assert_array_equal(row_max(values), values.max(axis=1))
    np.testing.assert_array_equal(row_argmax(values), values.argmax(axis=1))
    one = values[:, :1]
    np.testing.assert_array_equal(row_argmax(one), np.zeros(500, dtype=np.int64))


@pytest.mark.parametrize(
    "settings",
    [
        {"action_encoding": "shared", "target_every": 3},
        {"action_encoding": "feature", "target_every": 2},
        {"action_encoding": "per_action", "max_trees": 24, "min_transitions": 30},
    ],
)
def test_new_rows_values_in_one_pass_equal_separate_predictions(settings: dict) -> None:
    """``Q(X)``, ``Q(X2)`` and the target at ``X2`` and ``X`` of a new episode, read in one pass
    over the trees with each state evaluated once, are the four separate predictions to the bit,
    also where ``X2[i]`` is not ``X[i + 1]`` (a skipped step) and where it is ``-0.0`` for 0."""
    rng = np.random.default_rng(5)
    q = BoostedQ.build(3, 2, alpha0=0.3, alpha_decay=0.0, seed=1, steps_per_tree=2, **settings)
    for t in range(25):
        n = int(rng.integers(1, 10))
        X = np.round(rng.normal(size=(n + 1, 2)), 1)
        X2 = X[1:].copy()
        if n > 2:
            X2[1] += 0.5  # the next row does not start where this one ended
            X2[0] = np.where(X2[0] == 0.0, -0.0, X2[0])
        batch = Transitions(
            X[:-1], rng.integers(0, 3, n), rng.normal(size=n), X2, np.zeros(n, bool)
        )
        Q, Q2, T2, T = q._batch_values(batch)
        np.testing.assert_array_equal(Q, q.values(batch.X))
        np.testing.assert_array_equal(Q2, q.values(batch.X2))
        for values, states in ((T2, batch.X2), (T, batch.X)):
            target = q._values_of(states, 0, q.target.trees, True) + q._base_values(states)
            np.testing.assert_array_equal(values, target)
        q.update(batch, t)
    if settings.get("max_trees"):
        assert q.base_ is not None
