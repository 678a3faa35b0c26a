"""Tests of the toy benchmark environments: geql/Blackjack-v0 and geql/NChain-v0."""

from __future__ import annotations

import math
from collections import Counter
from fractions import Fraction
from functools import cache

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from scipy import stats

from geql.envs.blackjack import BlackjackEnv
from geql.envs.chain import NChainEnv
from geql.envs.registration import ENV_IDS, register_envs
from geql.errors import ConfigError

# Fixed seeds make the statistical tests deterministic; the thresholds leave a wide margin anyway.
Z_MAX = 4.5
N_EPISODES = 200_000
# The fast lane plays fewer episodes where the test still holds (the same test, less power).
EPISODE_COUNTS = [20_000, pytest.param(N_EPISODES, marks=pytest.mark.slow)]


@pytest.fixture(scope="module", autouse=True)
def _registered() -> None:
    register_envs()


def test_register_envs_is_idempotent() -> None:
    assert register_envs() == []
    for env_id in ENV_IDS:
        assert env_id in gym.registry


@pytest.mark.parametrize("env_id", ["geql/Blackjack-v0", "geql/NChain-v0"])
def test_check_env_passes(env_id: str) -> None:
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=False)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    env.step(env.action_space.sample())
    env.close()


# ----------------------------------------------------------------------------------- Blackjack


def _play(env: gym.Env, policy, n_episodes: int, seed: int) -> tuple[np.ndarray, Counter]:
    """Returns of ``n_episodes`` episodes and the counts of their first observations."""
    returns = np.empty(n_episodes)
    first_obs: Counter = Counter()
    env.reset(seed=seed)
    for i in range(n_episodes):
        obs, _ = env.reset()
        first_obs[tuple(int(v) for v in obs)] += 1
        terminated = truncated = False
        total = 0.0
        while not (terminated or truncated):
            obs, reward, terminated, truncated, _ = env.step(policy(obs))
            total += reward
        assert not truncated
        returns[i] = total
    return returns, first_obs


def _hit_below_20(obs: tuple[int, int, int]) -> int:
    return int(obs[0] < 20)


def _z(a: np.ndarray, b: np.ndarray) -> float:
    se = math.sqrt(a.var(ddof=1) / len(a) + b.var(ddof=1) / len(b))
    return (a.mean() - b.mean()) / se


@pytest.mark.slow
def test_blackjack_matches_gymnasium_sab() -> None:
    ours = gym.make("geql/Blackjack-v0").unwrapped
    reference = gym.make("Blackjack-v1", sab=True).unwrapped
    our_returns, our_first = _play(ours, _hit_below_20, N_EPISODES, seed=11)
    ref_returns, ref_first = _play(reference, _hit_below_20, N_EPISODES, seed=12)
    assert abs(_z(our_returns, ref_returns)) < Z_MAX
    exact = _exact_value(hit_below=20)
    assert abs(_z_exact(our_returns, exact)) < Z_MAX
    assert abs(_z_exact(ref_returns, exact)) < Z_MAX
    # Same support of first observations and homogeneous counts (two-sample chi-square).
    assert set(our_first) == set(ref_first)
    keys = sorted(our_first)
    table = np.array([[our_first[k] for k in keys], [ref_first[k] for k in keys]])
    assert table.min() >= 5
    assert stats.chi2_contingency(table).pvalue > 1e-4
    assert set(np.unique(our_returns)) <= {-1.0, 0.0, 1.0}


_CARD_PROBS = {v: Fraction(1, 13) for v in range(1, 10)} | {10: Fraction(4, 13)}


def _total(hard: int, ace: bool) -> int:
    return hard + 10 if ace and hard <= 11 else hard


@cache
def _dealer_final(hard: int, ace: bool) -> dict[int, Fraction]:
    """Exact distribution of the dealer's final total (22 = bust) from a hand."""
    total = _total(hard, ace)
    if total >= 17:
        return {min(total, 22): Fraction(1)}
    out: dict[int, Fraction] = {}
    for card, p in _CARD_PROBS.items():
        for final, q in _dealer_final(hard + card, ace or card == 1).items():
            out[final] = out.get(final, Fraction(0)) + p * q
    return out


@cache
def _player_final(hard: int, ace: bool, hit_below: int) -> dict[int, Fraction]:
    """Exact distribution of the player's final total (22 = bust) when hitting below a total."""
    total = _total(hard, ace)
    if total >= hit_below or total > 21:
        return {min(total, 22): Fraction(1)}
    out: dict[int, Fraction] = {}
    for card, p in _CARD_PROBS.items():
        for final, q in _player_final(hard + card, ace or card == 1, hit_below).items():
            out[final] = out.get(final, Fraction(0)) + p * q
    return out


def _exact_value(hit_below: int) -> Fraction:
    """Expected return of "hit while the total is below ``hit_below``", enumerated exactly."""
    value = Fraction(0)
    for p1, q1 in _CARD_PROBS.items():
        for p2, q2 in _CARD_PROBS.items():
            player_natural = {p1, p2} == {1, 10}
            player_final = _player_final(p1 + p2, 1 in (p1, p2), hit_below)
            for up, q3 in _CARD_PROBS.items():
                for hole, q4 in _CARD_PROBS.items():
                    q = q1 * q2 * q3 * q4
                    if player_natural:
                        value += q * (0 if {up, hole} == {1, 10} else 1)
                        continue
                    dealer_final = _dealer_final(up + hole, 1 in (up, hole))
                    for player, qp in player_final.items():
                        if player == 22:
                            value -= q * qp
                            continue
                        for dealer, qd in dealer_final.items():
                            outcome = 1 if dealer == 22 or player > dealer else -(player < dealer)
                            value += q * qp * qd * outcome
    return value


def _z_exact(returns: np.ndarray, exact: Fraction) -> float:
    return (returns.mean() - float(exact)) / (returns.std(ddof=1) / math.sqrt(len(returns)))


@pytest.mark.parametrize("episodes", EPISODE_COUNTS)
def test_blackjack_always_stick_matches_exact_value(episodes: int) -> None:
    exact = _exact_value(hit_below=0)
    assert float(exact) == pytest.approx(-0.183, abs=0.001)
    returns, _ = _play(gym.make("geql/Blackjack-v0"), lambda obs: 0, episodes, seed=3)
    assert abs(_z_exact(returns, exact)) < Z_MAX


def _rigged(monkeypatch: pytest.MonkeyPatch, cards: list[int]) -> BlackjackEnv:
    """A Blackjack env dealing ``cards`` in order: player, player, dealer up, dealer hole, ..."""
    env = BlackjackEnv()
    deck = iter(cards)
    monkeypatch.setattr(env, "_draw_card", lambda: next(deck))
    return env


@pytest.mark.parametrize(
    ("cards", "actions", "first_obs", "reward"),
    [
        ([1, 10, 10, 1], [0], (21, 10, 1), 0.0),  # natural vs natural: draw
        ([10, 1, 10, 7], [0], (21, 10, 1), 1.0),  # natural vs 17: win
        ([1, 10, 10, 1], [1], (21, 10, 1), 0.0),  # a natural is settled by any action
        ([1, 10, 5, 6, 10], [1], (21, 5, 1), 1.0),  # dealer's 21 in three cards loses to it
        ([10, 6, 10, 7, 10], [1], (16, 10, 0), -1.0),  # player busts at 26
        ([10, 2, 1, 6], [0], (12, 1, 0), -1.0),  # dealer soft 17 (A+6) sticks: 12 loses
        ([10, 7, 1, 6], [0], (17, 1, 0), 0.0),  # dealer soft 17 sticks: 17 draws
        ([10, 8, 6, 10, 10], [0], (18, 6, 0), 1.0),  # dealer busts at 26
        ([10, 8, 10, 9], [0], (18, 10, 0), -1.0),  # dealer 19 beats 18
        ([10, 9, 10, 2, 1, 5], [0], (19, 10, 0), 1.0),  # dealer 12+A=13 hits, +5 = 18 < 19
    ],
)
def test_blackjack_rules_with_rigged_deck(
    monkeypatch: pytest.MonkeyPatch, cards, actions, first_obs, reward
) -> None:
    env = _rigged(monkeypatch, cards)
    obs, _ = env.reset(seed=0)
    assert obs == first_obs
    for i, action in enumerate(actions):
        obs, r, terminated, truncated, _ = env.step(action)
        assert not truncated
        assert terminated == (i == len(actions) - 1)
    assert r == reward


def test_blackjack_soft_hand_becomes_hard(monkeypatch: pytest.MonkeyPatch) -> None:
    env = _rigged(monkeypatch, [1, 5, 10, 7, 10, 4, 10])
    assert env.reset()[0] == (16, 10, 1)
    obs, reward, terminated, _, _ = env.step(1)  # A+5+10: the ace must count 1 now
    assert (obs, reward, terminated) == ((16, 10, 0), 0.0, False)
    obs, reward, terminated, _, _ = env.step(1)  # +4 = 20
    assert (obs, reward, terminated) == ((20, 10, 0), 0.0, False)
    obs, reward, terminated, _, _ = env.step(0)  # dealer 17 (no draw needed), 20 wins
    assert (obs, reward, terminated) == ((20, 10, 0), 1.0, True)


def test_blackjack_bust_observation_fits_space(monkeypatch: pytest.MonkeyPatch) -> None:
    env = _rigged(monkeypatch, [1, 5, 5, 5, 5, 10, 10])  # soft 16 -> soft 21 -> hard 21 -> 31
    assert env.reset()[0] == (16, 5, 1)
    assert env.step(1)[:3] == ((21, 5, 1), 0.0, False)  # a soft 21 in three cards is no natural
    assert env.step(1)[:3] == ((21, 5, 0), 0.0, False)
    obs, reward, terminated, _, _ = env.step(1)
    assert obs == (31, 5, 0) and env.observation_space.contains(obs)
    assert (reward, terminated) == (-1.0, True)


def test_blackjack_rejects_bad_input() -> None:
    env = BlackjackEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(2)
    with pytest.raises(ValueError, match="render_mode"):
        BlackjackEnv(render_mode="human")
    ansi = BlackjackEnv(render_mode="ansi")
    ansi.reset(seed=0)
    assert "dealer shows" in ansi.render()


# -------------------------------------------------------------------------------------- n-Chain


@pytest.mark.parametrize(("n", "slip"), [(5, 0.2), (3, 0.35)])
def test_chain_dynamics_match_transition_model(n: int, slip: float) -> None:
    env = NChainEnv(n=n, slip=slip)
    prob, expected_reward = env.transition_model()
    assert prob.shape == (n, 2, n) and expected_reward.shape == (n, 2)
    np.testing.assert_allclose(prob.sum(axis=2), 1.0)
    env.reset(seed=5)
    samples = 20_000
    for s in range(n):
        for a in range(2):
            counts = np.zeros(n)
            rewards = np.empty(samples)
            for i in range(samples):
                env.state = s
                s2, rewards[i], terminated, truncated, _ = env.step(a)
                assert not (terminated or truncated)
                counts[s2] += 1
            support = prob[s, a] > 0
            assert counts[~support].sum() == 0
            if support.sum() > 1:
                expected = samples * prob[s, a, support]
                assert stats.chisquare(counts[support], expected).pvalue > 1e-4
            se = max(rewards.std(ddof=1), 1e-12) / math.sqrt(samples)
            assert abs(rewards.mean() - expected_reward[s, a]) < Z_MAX * se + 1e-9


def test_chain_rewards_without_slip() -> None:
    env = NChainEnv(n=4, slip=0.0, small=2.0, large=100.0)
    assert env.reset(seed=0) == (0, {})
    path = [env.step(0)[:2] for _ in range(5)]
    assert path == [(1, 0.0), (2, 0.0), (3, 0.0), (3, 100.0), (3, 100.0)]
    assert env.step(1)[:2] == (0, 2.0)
    assert env.step(1)[:2] == (0, 2.0)
    always_slip = NChainEnv(n=4, slip=1.0, large=10.0)
    always_slip.reset(seed=0)
    assert always_slip.step(1)[:2] == (1, 0.0)  # return slips into forward
    assert always_slip.step(0)[:2] == (0, 2.0)  # forward slips into return


def test_chain_default_model_values() -> None:
    env = gym.make("geql/NChain-v0").unwrapped
    assert (env.n, env.slip, env.small, env.large) == (5, 0.2, 2.0, 100.0)
    prob, reward = env.transition_model()
    assert prob[4, 0, 4] == pytest.approx(0.8) and prob[4, 0, 0] == pytest.approx(0.2)
    assert reward[4, 0] == pytest.approx(0.8 * 100 + 0.2 * 2)
    assert reward[0, 1] == pytest.approx(0.8 * 2)
    assert prob[0, 1, 0] == pytest.approx(0.8) and prob[0, 1, 1] == pytest.approx(0.2)


def test_chain_truncates_at_1000_steps() -> None:
    env = gym.make("geql/NChain-v0")
    env.reset(seed=1)
    env.action_space.seed(1)
    for t in range(1, 1001):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        assert not terminated
        assert truncated == (t == 1000)
    assert gym.make("geql/NChain-v0", n=7, large=10.0).unwrapped.n == 7


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n": 1}, "n "),
        ({"n": 2.5}, "n "),
        ({"n": True}, "n "),
        ({"slip": -0.1}, "slip"),
        ({"slip": 1.5}, "slip"),
        ({"slip": float("nan")}, "slip"),
        ({"small": float("inf")}, "small"),
        ({"large": "big"}, "large"),
        ({"render_mode": "human"}, "render_mode"),
    ],
)
def test_chain_rejects_bad_parameters(kwargs: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        NChainEnv(**kwargs)


def test_chain_rejects_bad_action_and_renders() -> None:
    env = NChainEnv(n=3, render_mode="ansi")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(2)
    assert env.render() == "[0]  1   2 "
