"""Agents end to end in Python: determinism, save/load, bad input, each approximator's update."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import geql
from geql.agents.rmax import value_iteration
from geql.api import options_taken
from geql.approximators.batch import BatchTreeQ
from geql.approximators.booster import BoostedQ
from geql.approximators.linear import LinearQ
from geql.approximators.tabular import TabularQ
from geql.envs.chain import NChainEnv
from geql.errors import ConfigError, CorruptFileError, EnvironmentMismatchError, UnsafeFileError
from geql.schedules import HarmonicSchedule
from geql.transitions import Transitions

Q_LEARNERS = [
    ("booster", "uniform"),
    ("booster", "iauu"),
    ("linear", "iauu"),
    ("batchboost", "uniform"),
    ("forest", "iauu"),
]


def _blackjack() -> gym.Env:
    return gym.make("geql/Blackjack-v0")


def _nchain(steps: int = 50) -> gym.Env:
    return gym.make("geql/NChain-v0", max_episode_steps=steps)


SMALL = {"retrain_every": 10, "batch_window": 10, "collapser_samples": 300}


def _small(approximator: str, exploration: str | None) -> dict:
    """The small-run settings that this agent takes."""
    return options_taken(approximator, exploration, SMALL)


@pytest.mark.parametrize("approximator,exploration", Q_LEARNERS)
def test_same_seed_same_returns(approximator: str, exploration: str) -> None:
    settings = _small(approximator, exploration)
    runs = [
        geql.make_agent(_blackjack(), approximator, exploration, seed=7, **settings).learn(40)
        for _ in range(2)
    ]
    np.testing.assert_array_equal(runs[0], runs[1])
    other = geql.make_agent(_blackjack(), approximator, exploration, seed=8, **settings).learn(40)
    assert not np.array_equal(runs[0], other)


@pytest.mark.parametrize(
    "approximator,exploration", [("tabular", "uniform"), ("tabular", "iauu"), ("rmax", None)]
)
def test_tabular_agents_are_deterministic(approximator: str, exploration: str | None) -> None:
    runs = [
        geql.make_agent(_nchain(), approximator, exploration, seed=3).learn(5) for _ in range(2)
    ]
    np.testing.assert_array_equal(runs[0], runs[1])


@pytest.mark.parametrize(
    "env_factory,approximator,exploration",
    [(_blackjack, a, e) for a, e in Q_LEARNERS]
    + [(_nchain, "tabular", "iauu"), (_nchain, "rmax", None)],
)
def test_save_load_round_trip(tmp_path, env_factory, approximator, exploration) -> None:
    env = env_factory()
    agent = geql.make_agent(
        env,
        approximator,
        exploration,
        seed=1,
        **_small(approximator, exploration),
    )
    agent.learn(30)
    path = tmp_path / "agent.npz"
    agent.save(path)
    restored = geql.load(path, env=env_factory())
    observations = [env.observation_space.sample() for _ in range(50)]
    for obs in observations:
        np.testing.assert_array_equal(agent.action_values(obs), restored.action_values(obs))
        assert agent.predict(obs) == restored.predict(obs)
    assert restored.episodes_done_ == 30
    assert restored.name == agent.name
    restored.learn(2)  # a restored agent keeps learning


def _rewrite_meta(path, change) -> None:
    with np.load(path, allow_pickle=False) as data:
        arrays = {key: data[key] for key in data.files}
    meta = json.loads(str(arrays["meta"]))
    change(meta)
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(path, **arrays)


def test_a_saved_agent_loads_without_naming_its_env(tmp_path) -> None:
    # The file records the env's spec: its id, keyword arguments and time limit.
    env = gym.make("geql/NChain-v0", max_episode_steps=7, slip=0.5)
    agent = geql.make_agent(env, "tabular", "uniform", seed=2)
    agent.learn(5)
    path = tmp_path / "agent.npz"
    agent.save(path)
    restored = geql.load(path)
    assert restored.env.spec.id == "geql/NChain-v0" and restored.env.spec.max_episode_steps == 7
    assert restored.env.unwrapped.slip == 0.5 and restored.episodes_done_ == 5
    for obs in range(5):
        assert restored.predict(obs) == agent.predict(obs)
    # A file written before the spec was recorded loads by its id.
    _rewrite_meta(path, lambda meta: meta["env"].pop("spec"))
    assert (
        geql.load(path).env.spec.max_episode_steps == gym.spec("geql/NChain-v0").max_episode_steps
    )
    # An env without a spec (made directly) records none: the env must then be given.
    bare = NChainEnv()
    plain = geql.make_agent(bare, "tabular", "uniform", seed=2)
    plain.save(path)
    with pytest.raises(EnvironmentMismatchError, match="does not record the env.*pass the env"):
        geql.load(path)
    assert geql.load(path, env=NChainEnv()).predict(0) == plain.predict(0)
    # A stored entry point other than the registered one is refused, never imported.
    agent.save(path)
    _rewrite_meta(path, lambda meta: meta["env"].update(spec=meta["env"]["spec"].replace(
        "geql.envs.chain:NChainEnv", "geql.envs.gone:NChainEnv")))  # fmt: skip
    with pytest.raises(UnsafeFileError, match="entry_point 'geql.envs.gone:NChainEnv'"):
        geql.load(path)
    # A recorded env that cannot be made any more (its package gone) is one clear error.
    if "geql-test/Gone-v0" not in gym.registry:
        gym.register("geql-test/Gone-v0", entry_point="geql.envs.gone:NChainEnv")
    agent.save(path)
    _rewrite_meta(path, lambda meta: meta["env"].update(id="geql-test/Gone-v0", spec=None))
    with pytest.raises(EnvironmentMismatchError, match="cannot make the env .*geql-test/Gone-v0"):
        geql.load(path)


def test_learn_on_a_budget_of_env_steps_finishes_the_episode_that_reaches_it() -> None:
    agent = geql.make_agent("CartPole-v1", "booster", seed=4)
    returns = agent.learn(total_timesteps=1_000)
    lengths = agent.history_.lengths
    assert sum(lengths) >= 1_000 > sum(lengths[:-1]) and len(returns) == len(lengths)
    # The same run as a callback that stops at the budget (what the benchmarks did before).
    twin, seen = geql.make_agent("CartPole-v1", "booster", seed=4), [0]

    def stop_at_budget(record) -> bool:
        seen[0] += record.length
        return seen[0] < 1_000

    np.testing.assert_array_equal(twin.learn(10**9, callback=stop_at_budget), returns)
    more = agent.learn(total_timesteps=200)  # a second call: a fresh budget, the run continues
    assert sum(agent.history_.lengths[len(returns) :]) >= 200 and len(more) >= 1
    assert len(agent.learn(total_timesteps=0)) == 0 and len(agent.learn(0)) == 0
    for bad, message in [
        ({}, "needs a budget: give episodes or total_timesteps"),
        ({"episodes": 5, "total_timesteps": 5}, "not both"),
        ({"total_timesteps": -1}, "total_timesteps must be a non-negative int, got -1"),
        ({"total_timesteps": 2.5}, "total_timesteps must be a non-negative int, got 2.5"),
        ({"episodes": True}, "episodes must be a non-negative int, got True"),
    ]:
        with pytest.raises(ConfigError, match=message):
            agent.learn(**bad)


def _updates_seen(agent) -> list[int]:
    """The sizes of the batches ``agent``'s Q-function is updated on from now on."""
    sizes, update = [], agent.q_function.update

    def recording(batch, t):
        sizes.append(len(batch))
        return update(batch, t)

    agent.q_function.update = recording
    return sizes


@pytest.mark.parametrize("method", ["booster", "linear", "tabular"])
def test_an_endless_episode_is_learned_in_segments_and_cut_past_the_budget(
    method, monkeypatch
) -> None:
    import geql.agents.base as base

    monkeypatch.setattr(base, "MAX_OVERRUN", 120)
    # NChainEnv made directly has no time limit: its one episode never ends by itself.
    agent = geql.make_agent(NChainEnv(), method, seed=0, segment_steps=100)
    sizes = _updates_seen(agent)
    agent.learn(total_timesteps=230)
    # Cut at the budget plus the overrun (230 + 120), updated after every 100 of its steps.
    assert list(agent.history_.lengths) == [350] and sizes == [100, 100, 100, 50]
    whole = geql.make_agent(NChainEnv(), method, seed=0, segment_steps=0)
    sizes = _updates_seen(whole)
    whole.learn(total_timesteps=230)
    assert list(whole.history_.lengths) == [350] and sizes == [350]  # at its end only
    # Episodes shorter than a segment: one update each, as Algorithm 1.
    short = geql.make_agent(_nchain(50), method, seed=0, segment_steps=100)
    sizes = _updates_seen(short)
    short.learn(3)
    assert sizes == [50, 50, 50]
    with pytest.raises(ConfigError, match="segment_steps"):
        geql.make_agent(_nchain(), method, segment_steps=-1)


def test_an_episode_budget_has_no_step_limit_and_rmax_is_cut_past_a_step_budget(
    monkeypatch,
) -> None:
    import geql.agents.base as base

    monkeypatch.setattr(base, "MAX_OVERRUN", 40)
    agent = geql.make_agent(NChainEnv(), "rmax", seed=0)
    agent.learn(total_timesteps=25)
    assert list(agent.history_.lengths) == [65]
    assert agent._step_limit is None  # nothing left over for a learn() by episodes
    limited = geql.make_agent(_nchain(30), "booster", seed=0)
    limited.learn(2)
    assert list(limited.history_.lengths) == [30, 30]


def test_greedy_evaluation_cuts_an_episode_that_never_ends() -> None:
    class Forward:
        def predict(self, obs) -> int:
            return 0  # forward along the chain: 100 at the end, forever, no time limit

    returns = geql.evaluate_greedy(Forward(), NChainEnv(slip=0.0), 2, seed=0, max_steps=30)
    assert returns.shape == (2,) and np.all(returns == returns[0]) and returns[0] > 0
    longer = geql.evaluate_greedy(Forward(), NChainEnv(slip=0.0), 1, seed=0, max_steps=60)
    assert longer[0] > returns[0]
    rollouts = geql.greedy_rollouts(Forward(), NChainEnv(slip=0.0), 2, seed=0, max_steps=30)
    np.testing.assert_array_equal(rollouts.returns, returns)
    assert rollouts.lengths.tolist() == [30, 30] and rollouts.cut.tolist() == [True, True]
    ended = geql.greedy_rollouts(Forward(), _nchain(20), 2, seed=0, max_steps=30)
    assert ended.lengths.tolist() == [20, 20] and not ended.cut.any()  # the time limit ends them


def test_predict_is_greedy_by_default_and_samples_the_explorer_when_asked() -> None:
    """An untrained Q is all ties: greedy breaks them at random (never the lowest index every
    time, which on a sparse task is worse than random play), and so does the behaviour policy
    (epsilon-greedy, ties at random). A Q without ties is greedy: the argmax every time. IAUU's
    counts are left as they were."""
    for exploration, settings in (("uniform", {}), ("iauu", {"collapser_samples": 50})):
        agent = geql.make_agent("CartPole-v1", "linear", exploration, seed=0, **settings)
        obs, _ = agent.env.reset(seed=0)
        assert {agent.predict(obs)[0] for _ in range(40)} == {0, 1}
        agent._action_values = lambda obs: np.array([0.0, 1e-9])
        assert {agent.predict(obs)[0] for _ in range(40)} == {1}
        del agent._action_values
        counts = getattr(agent.explorer, "counts_", np.zeros(1)).copy()
        assert {agent.predict(obs, deterministic=False)[0] for _ in range(40)} == {0, 1}
        np.testing.assert_array_equal(getattr(agent.explorer, "counts_", np.zeros(1)), counts)


def test_learn_returns_array_and_history(tmp_path) -> None:
    agent = geql.make_agent("geql/Blackjack-v0", "booster", "uniform", seed=0)
    seen = []
    returns = agent.learn(episodes=25, callback=lambda record: seen.append(record.index))
    assert isinstance(returns, np.ndarray) and returns.shape == (25,)
    assert seen == list(range(25))
    columns = agent.history_.to_dict()
    assert set(columns) >= {"return", "length", "wall_time", "cpu_time"}
    np.testing.assert_array_equal(columns["return"], returns)
    assert np.isfinite(columns["cpu_time"]).all() and (columns["cpu_time"] >= 0).all()
    assert (columns["length"] >= 1).all()
    more = agent.learn(episodes=10, callback=lambda record: record.index < 29)
    assert len(more) == 5  # the callback stopped learning at episode index 29


def test_bad_inputs_give_clear_errors(tmp_path) -> None:
    with pytest.raises(ConfigError, match="unknown approximator 'deep'"):
        geql.make_agent(_blackjack(), "deep")
    with pytest.raises(ConfigError, match="unknown exploration"):
        geql.make_agent(_blackjack(), "booster", "boltzmann")
    with pytest.raises(ConfigError, match="unknown hyperparameter"):
        geql.make_agent(_blackjack(), "booster", "uniform", learning_rat=0.1)
    with pytest.raises(EnvironmentMismatchError, match="Discrete action space"):
        geql.make_agent(gym.make("Pendulum-v1"), "booster")
    with pytest.raises(EnvironmentMismatchError, match="tabular"):
        geql.make_agent(gym.make("CartPole-v1"), "tabular")
    with pytest.raises(ConfigError, match="rmax_rmax"):
        geql.make_agent(_blackjack(), "rmax")
    with pytest.raises(CorruptFileError, match="does not exist"):
        geql.load(tmp_path / "missing.npz", env=_blackjack())
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip file at all")
    with pytest.raises(CorruptFileError, match="corrupt"):
        geql.load(garbage, env=_blackjack())
    agent = geql.make_agent(_blackjack(), "booster", "uniform", seed=0)
    agent.learn(5)
    good = tmp_path / "good.npz"
    agent.save(good)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[:200])
    with pytest.raises(CorruptFileError):
        geql.load(truncated, env=_blackjack())
    with pytest.raises(EnvironmentMismatchError, match="trained on geql/Blackjack-v0, not on"):
        geql.load(good, env=_nchain())
    np.savez(tmp_path / "other.npz", weights=np.zeros(3))
    with pytest.raises(CorruptFileError, match="not a geql agent"):
        geql.load(tmp_path / "other.npz", env=_blackjack())
    assert good.exists() and good.stat().st_size > 200  # nothing on disk was harmed


def _one_transition_batch(x: list[float], action: int, reward: float) -> Transitions:
    return Transitions(
        np.array([x]), np.array([action]), np.array([reward]), np.array([x]), np.array([True])
    )


def test_booster_update_adds_alpha_times_the_residual_tree() -> None:
    q = BoostedQ.build(2, 1, gamma=0.9, alpha0=0.5, alpha_decay=0.0)
    X = np.array([[0.0], [1.0], [2.0], [3.0]])
    batch = Transitions(
        X,
        np.array([0, 0, 0, 1]),
        np.array([1.0, 2.0, 3.0, 4.0]),
        X,
        np.array([True, True, True, True]),
    )
    q.update(batch, t=0)
    # Depth-2 trees fit three (action 0) and one (action 1) rows exactly: Q = 0.5 * residual.
    np.testing.assert_allclose(q.values(X[:3])[:, 0], [0.5, 1.0, 1.5])
    np.testing.assert_allclose(q.values(X[3:])[:, 1], [2.0])
    assert q.n_trees == 2
    q.update(batch, t=0)
    np.testing.assert_allclose(q.values(X[:3])[:, 0], [0.75, 1.5, 2.25])  # half the rest


def test_booster_window_refits_recent_episodes() -> None:
    q = BoostedQ.build(1, 1, gamma=0.0, alpha0=1.0, alpha_decay=0.0, window=2)
    q.update(_one_transition_batch([0.0], 0, 1.0), t=0)
    q.update(_one_transition_batch([5.0], 0, 3.0), t=1)
    # The second tree saw both episodes: residuals 0 at x=0 and 3 at x=5.
    np.testing.assert_allclose(q.values(np.array([[0.0], [5.0]]))[:, 0], [1.0, 3.0])
    with pytest.raises(ConfigError, match="window"):
        BoostedQ.build(1, 1, window=0)


def test_linear_update_moves_a_fraction_alpha_to_the_target() -> None:
    q = LinearQ(2, 3, gamma=0.0, alpha=HarmonicSchedule(0.25, 0.0))
    q.update(_one_transition_batch([3.0, 10.0, 1.0], 1, 2.0), t=0)
    assert q.values(np.array([[3.0, 10.0, 1.0]]))[0, 1] == pytest.approx(0.5)
    assert q.values_row(np.array([3.0, 10.0, 1.0]))[0] == 0.0


def test_tabular_q_learning_step() -> None:
    q = TabularQ(2, 3, gamma=0.5, alpha=HarmonicSchedule(0.5, 0.0))
    q.table_[2] = [4.0, 6.0]
    q.observe_step(np.array([0.0]), 1, 1.0, np.array([2.0]), False, t=0)
    assert q.table_[0, 1] == pytest.approx(0.5 * (1.0 + 0.5 * 6.0))
    q.observe_step(np.array([1.0]), 0, 1.0, np.array([2.0]), True, t=0)
    assert q.table_[1, 0] == pytest.approx(0.5)


def test_batch_model_changes_only_at_retrains() -> None:
    q = BatchTreeQ(2, 1, "batchboost", gamma=0.0, retrain_every=3, batch_window=2, n_trees=20)
    probe = np.array([[0.0], [1.0]])
    for episode in range(2):
        q.update(_one_transition_batch([float(episode)], 0, 1.0 + episode), t=episode)
        np.testing.assert_array_equal(q.values(probe), 0.0)
    q.update(_one_transition_batch([5.0], 0, 7.0), t=2)
    assert q.n_trees_per_action_ == 20 and q.ensemble_.n_trees == 20
    # Retrained on the last two episodes only (rewards 2 and 7 at x = 1 and 5).
    fitted = q.values(np.array([[1.0], [5.0]]))[:, 0]
    assert fitted[0] < fitted[1]
    assert abs(fitted.mean() - 4.5) < 0.5
    forest = BatchTreeQ(2, 1, "forest", gamma=0.0, retrain_every=1, n_trees=15, seed=0)
    forest.update(_one_transition_batch([0.0], 1, 2.0), t=0)
    assert forest.values(probe)[0, 1] == pytest.approx(2.0)
    with pytest.raises(ConfigError, match="method"):
        BatchTreeQ(2, 1, "xgboost")


def test_value_iteration_solves_a_known_chain() -> None:
    # Two states, one action each: 0 -> 1 (reward 0), 1 -> 1 (reward 1): V(1) = 1 / (1 - gamma).
    rewards = np.array([[0.0], [1.0]])
    transitions = np.zeros((2, 1, 3))
    transitions[0, 0, 1] = transitions[1, 0, 1] = 1.0
    known = np.ones((2, 1), dtype=bool)
    q = value_iteration(rewards, transitions, known, gamma=0.5, v_max=100.0)
    np.testing.assert_allclose(q[:, 0], [1.0, 2.0], atol=1e-6)
    q_unknown = value_iteration(rewards, transitions, np.array([[True], [False]]), 0.5, 100.0)
    np.testing.assert_allclose(q_unknown[:, 0], [50.0, 100.0], atol=1e-6)


def test_rmax_learns_to_walk_the_chain() -> None:
    agent = geql.make_agent(_nchain(200), "rmax", seed=0, rmax_m=5)
    agent.learn(10)
    chain = _nchain().unwrapped
    # Without rmax_rmax, R_max is the largest expected one-step reward: 0.8 * 100 + 0.2 * 2.
    assert agent.r_max == pytest.approx(80.4) and agent.config["rmax_rmax"] is None
    assert [agent.predict(s)[0] for s in range(chain.n)] == [0] * chain.n  # forward everywhere


def test_visual_featurizer_agent_saves_and_loads(tmp_path) -> None:
    def env_factory() -> gym.Env:
        return gym.make("geql/VisualGridWorld-v0", width=160, height=120)

    env = env_factory()
    agent = geql.make_agent(
        env,
        "booster",
        "iauu",
        featurizer="visual",
        seed=0,
        vision_frames=40,
        vision_every=4,
        collapser_samples=200,
    )
    assert agent.featurizer.name == "visual" and agent.featurizer.n_features == 127
    agent.learn(2)
    path = tmp_path / "visual.npz"
    agent.save(path)
    restored = geql.load(path, env=env_factory())
    obs, _ = env_factory().reset(seed=0)
    np.testing.assert_array_equal(agent.featurizer(obs), restored.featurizer(obs))
    np.testing.assert_array_equal(agent.action_values(obs), restored.action_values(obs))
