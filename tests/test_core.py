"""Unit tests of the building blocks: schedules, TD targets, exploration, featurizers."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces
from scipy import stats

from geql.errors import ConfigError, EnvironmentMismatchError
from geql.exploration import (
    IAUU,
    EpsilonUniform,
    StateCollapser,
    gibbs_probabilities,
    greedy_action,
)
from geql.featurizers import default_featurizer
from geql.schedules import HarmonicSchedule
from geql.transitions import Transitions, td_targets


def test_harmonic_schedule_matches_the_paper() -> None:
    epsilon = HarmonicSchedule(0.4, 0.04)
    assert epsilon(0) == pytest.approx(0.4)
    assert epsilon(25) == pytest.approx(0.2)
    assert epsilon(100) == pytest.approx(0.4 / 5.0)
    with pytest.raises(ValueError, match="decay"):
        HarmonicSchedule(0.4, -1.0)


def _batch(terminated: list[bool]) -> Transitions:
    n = len(terminated)
    return Transitions(
        X=np.zeros((n, 2)),
        A=np.zeros(n, dtype=np.int64),
        R=np.ones(n),
        X2=np.zeros((n, 2)),
        terminated=np.array(terminated),
    )


def test_td_targets_bootstrap_unless_terminated() -> None:
    batch = _batch([False, True])
    next_values = np.array([[1.0, 3.0], [5.0, 7.0]])
    targets = td_targets(batch, next_values, gamma=0.5)
    # A truncated (not terminated) transition still bootstraps: 1 + 0.5 * 3.
    np.testing.assert_allclose(targets, [2.5, 1.0])


def test_transitions_validate_lengths_and_concatenate() -> None:
    with pytest.raises(ValueError, match="same length"):
        Transitions(
            np.zeros((2, 1)), np.zeros(3, int), np.zeros(2), np.zeros((2, 1)), np.zeros(2, bool)
        )
    joined = Transitions.concatenate([_batch([False]), _batch([True, False])])
    assert len(joined) == 3
    assert joined.terminated.tolist() == [False, True, False]


def test_gibbs_probabilities_are_stable_and_favour_rare_actions() -> None:
    p = gibbs_probabilities(np.array([1e6, 1e6 + 1.0, 1e6 + 3.0]), rho=1.0)
    expected = np.exp([0.0, -1.0, -3.0])
    np.testing.assert_allclose(p, expected / expected.sum())
    assert np.isfinite(p).all()


def test_greedy_action_breaks_ties_uniformly() -> None:
    rng = np.random.default_rng(0)
    q_row = np.array([1.0, 0.0, 1.0, 1.0])
    picks = np.bincount([greedy_action(q_row, rng) for _ in range(6000)], minlength=4)
    assert picks[1] == 0
    assert stats.chisquare(picks[[0, 2, 3]]).pvalue > 1e-4
    assert greedy_action(np.array([0.0, 2.0, 1.0]), rng) == 1


def _fitted_identity(n_states: int) -> StateCollapser:
    return StateCollapser(n_states, identity=True).fit(np.empty((0, 1)), np.random.default_rng(0))


def test_iauu_samples_from_the_gibbs_distribution() -> None:
    explorer = IAUU(
        3, HarmonicSchedule(1.0, 0.0), _fitted_identity(1), rho=0.5, count="exploration"
    )
    explorer.counts_[0] = [0.0, 1.0, 4.0]
    expected = gibbs_probabilities(explorer.counts_[0].copy(), 0.5)
    rng = np.random.default_rng(1)
    picks = np.zeros(3)
    for _ in range(20_000):
        frozen = explorer.counts_.copy()
        picks[explorer.choose(np.array([0.0]), np.zeros(3), 0, rng)] += 1
        explorer.counts_ = frozen  # keep the distribution fixed while sampling it
    assert stats.chisquare(picks, expected * picks.sum()).pvalue > 1e-4


def test_iauu_counting_modes() -> None:
    greedy_only = HarmonicSchedule(0.0, 0.0)
    rng = np.random.default_rng(0)
    counts_all = IAUU(2, greedy_only, _fitted_identity(2), count="all")
    counts_explore = IAUU(2, greedy_only, _fitted_identity(2), count="exploration")
    for explorer in (counts_all, counts_explore):
        for _ in range(5):
            explorer.choose(np.array([1.0]), np.array([0.0, 1.0]), 0, rng)
    assert counts_all.counts_.tolist() == [[0, 0], [0, 5]]
    assert counts_explore.counts_.sum() == 0


def test_iauu_uniform_mix_and_validation() -> None:
    explorer = IAUU(2, HarmonicSchedule(1.0), _fitted_identity(1), rho=50.0, uniform_mix=0.2)
    explorer.counts_[0] = [0.0, 10.0]
    np.testing.assert_allclose(explorer.probabilities(0), [0.9, 0.1], atol=1e-9)
    with pytest.raises(ConfigError, match="rho"):
        IAUU(2, HarmonicSchedule(1.0), _fitted_identity(1), rho=0.0)
    with pytest.raises(ConfigError, match="count"):
        IAUU(2, HarmonicSchedule(1.0), _fitted_identity(1), count="sometimes")
    with pytest.raises(ConfigError, match="fitted"):
        IAUU(2, HarmonicSchedule(1.0), StateCollapser(4))


def test_epsilon_uniform_explores_at_rate_epsilon() -> None:
    explorer = EpsilonUniform(4, HarmonicSchedule(0.4, 0.0))
    rng = np.random.default_rng(3)
    q_row = np.array([0.0, 0.0, 5.0, 0.0])
    picks = np.bincount([explorer.choose(q_row, q_row, 0, rng) for _ in range(20_000)], minlength=4)
    # The greedy action 2 is taken with probability 0.6 + 0.4 / 4 = 0.7.
    assert abs(picks[2] / picks.sum() - 0.7) < 0.02


def test_state_collapser_standardizes_and_caps_clusters() -> None:
    rng = np.random.default_rng(0)
    # Feature 0 is wide, feature 1 a flag: standardizing lets the flag split the clusters.
    X = np.column_stack([rng.uniform(0, 1000, 400), rng.integers(0, 2, 400)])
    collapser = StateCollapser(2).fit(X, np.random.default_rng(1))
    labels = np.array([collapser.predict(x) for x in X])
    assert len(set(labels[X[:, 1] == 0])) == 1 and len(set(labels[X[:, 1] == 1])) == 1
    small = StateCollapser(10).fit(np.array([[0.0], [1.0], [1.0]]), np.random.default_rng(0))
    assert small.n_clusters_ == 2
    restored = StateCollapser.from_arrays(collapser.to_arrays("p_"), "p_")
    assert [restored.predict(x) for x in X[:20]] == labels[:20].tolist()


def test_default_featurizers_follow_the_observation_space() -> None:
    blackjack = spaces.Tuple((spaces.Discrete(32), spaces.Discrete(11), spaces.Discrete(2)))
    featurize = default_featurizer(blackjack)
    assert featurize.n_features == 3
    np.testing.assert_array_equal(featurize((14, 10, 1)), [14.0, 10.0, 1.0])
    tabular = default_featurizer(blackjack, tabular=True)
    assert tabular.n_states == 32 * 11 * 2
    assert tabular((14, 10, 1))[0] == np.ravel_multi_index((14, 10, 1), (32, 11, 2))
    chain = default_featurizer(spaces.Discrete(5))
    np.testing.assert_array_equal(chain(3), [0, 0, 0, 1, 0])
    assert default_featurizer(spaces.Discrete(5), tabular=True)(3)[0] == 3.0
    box = default_featurizer(spaces.Box(0, 1, (2, 3)))
    assert box.n_features == 6 and box(np.ones((2, 3))).shape == (6,)
    mixed = spaces.Dict({"a": spaces.Box(0, 1, (2,)), "b": spaces.MultiBinary(3)})
    mixed_featurize = default_featurizer(mixed)
    assert mixed_featurize.n_features == 5
    value = mixed_featurize({"a": np.array([0.5, 0.25]), "b": np.array([1, 0, 1])})
    np.testing.assert_array_equal(value, [0.5, 0.25, 1, 0, 1])
    with pytest.raises(EnvironmentMismatchError, match="tabular"):
        default_featurizer(spaces.Box(0, 1, (2,)), tabular=True)


def test_featurizers_resolve_by_name() -> None:
    from geql.featurizers import Featurizer, resolve_featurizer

    space = spaces.Discrete(4)
    assert resolve_featurizer("default", space, tabular=True).n_states == 4
    assert resolve_featurizer(None, space, tabular=False).n_features == 4
    custom = Featurizer(lambda obs: np.array([float(obs)]), 1, name="mine")
    assert resolve_featurizer(custom, space, tabular=False) is custom
    with pytest.raises(EnvironmentMismatchError, match="unknown featurizer 'pixels'"):
        resolve_featurizer("pixels", space, tabular=False)


def _episode(rng: np.random.Generator, start: int, n: int, d: int = 3) -> Transitions:
    X = rng.normal(size=(n, d))
    return Transitions(
        X=X,
        A=np.arange(start, start + n, dtype=np.int64),  # each row's number in the run
        R=rng.normal(size=n),
        X2=X + 1.0,
        terminated=rng.random(n) < 0.5,
    )


@pytest.mark.parametrize("size, min_transitions", [(1, 0), (3, 0), (1, 25), (4, 40), (2, 500)])
def test_episode_window_is_the_latest_episodes_concatenated(
    size: int, min_transitions: int
) -> None:
    """What ``EpisodeWindow.add`` returns: the shortest run of latest episodes holding ``size``
    episodes and ``min_transitions`` rows, as concatenating them gives; and a batch it returned
    keeps its values through every later add (its store grows, moves and drops rows)."""
    from geql.approximators.base import EpisodeWindow

    rng = np.random.default_rng(size * 1000 + min_transitions)
    window = EpisodeWindow(size, min_transitions)
    episodes: list[Transitions] = []
    returned: list[tuple[Transitions, Transitions]] = []
    start = 0
    for n in rng.integers(0, 30, 200):  # empty episodes too
        episodes.append(_episode(rng, start, int(n)))
        start += int(n)
        got = window.add(episodes[-1])
        k = 1  # the expected window: the fewest latest episodes meeting both bounds
        while k < len(episodes) and (
            k < size or sum(len(e) for e in episodes[-k:]) < min_transitions
        ):
            k += 1
        expected = Transitions.concatenate(episodes[-k:])
        returned.append((got, expected))
        for name in ("X", "A", "R", "X2", "terminated"):
            assert np.array_equal(getattr(got, name), getattr(expected, name))
    for got, expected in returned:  # nothing written since changed what an earlier add gave
        for name in ("X", "A", "R", "X2", "terminated"):
            assert np.array_equal(getattr(got, name), getattr(expected, name))


def test_episode_window_promotes_types_as_concatenation_would() -> None:
    """float32 features, then float64 ones: the window holds both exactly, in float64."""
    from geql.approximators.base import EpisodeWindow

    rng = np.random.default_rng(0)
    window = EpisodeWindow(1, 10)
    low = _episode(rng, 0, 6)
    low = Transitions(low.X.astype(np.float32), low.A, low.R, low.X2.astype(np.float32),
                      low.terminated)  # fmt: skip
    window.add(low)
    high = _episode(rng, 6, 6)
    got = window.add(high)
    expected = Transitions.concatenate([low, high])
    assert got.X.dtype == np.float64 and np.array_equal(got.X, expected.X)
    assert np.array_equal(got.X2, expected.X2)


def test_episode_window_of_one_episode_is_that_episode() -> None:
    """Algorithm 1's window (one episode, no row minimum) is the batch itself, whatever the
    shape of the one before it (an empty episode's features may be flat)."""
    from geql.approximators.base import EpisodeWindow

    rng = np.random.default_rng(1)
    window = EpisodeWindow(1, 0)
    empty = Transitions(np.zeros(0), np.zeros(0, np.int64), np.zeros(0), np.zeros(0),
                        np.zeros(0, bool))  # fmt: skip
    assert window.add(empty) is empty
    batch = _episode(rng, 0, 5)
    assert window.add(batch) is batch
