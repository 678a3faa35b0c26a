"""Unit tests of the experiment system's pure parts: specs, store, statistics, claims, plots."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from geql.errors import ConfigError, CorruptFileError
from geql.experiments.claims import evaluate_claim
from geql.experiments.plots import plot_running_average, style_for
from geql.experiments.spec_rules import validate_claim
from geql.experiments.specs import (
    ClaimSpec,
    ConfigSpec,
    available_specs,
    load_spec,
    spec_from_dict,
)
from geql.experiments.stats import (
    mean_and_stderr,
    paired_test,
    running_average,
    trial_metrics,
    welch_test,
)
from geql.experiments.store import ResultStore


def small_spec_dict(**changes):
    data = {
        "name": "toy",
        "title": "Toy",
        "env_id": "geql/NChain-v0",
        "seed": 7,
        "scales": {"quick": {"trials": 3, "episodes": 4}, "paper": {"trials": 5, "episodes": 6}},
        "grid": {"approximators": ["tabular"], "explorations": ["iauu", "uniform"]},
        "configs": [{"name": "rmax", "approximator": "rmax"}],
        "claims": [
            {"id": "c", "text": "t", "kind": "greater", "pairs": [["rmax", "tabular-iauu"]]}
        ],
    }
    data.update(changes)
    return data


# -- specs ------------------------------------------------------------------------------------


def test_shipped_specs_load_and_name_configs_like_the_paper():
    assert {"blackjack", "nchain"} <= set(available_specs())
    blackjack = load_spec("blackjack")
    # The paper's 8 configs under the paper preset, and GEQL under geql's defaults beside them.
    assert len(blackjack.configs) == 10 and blackjack.config("booster-iauu").exploration == "iauu"
    assert blackjack.scale("paper").trials == 100 and blackjack.scale("paper").episodes == 500
    assert blackjack.agent_kwargs["retrain_every"] == 50
    assert blackjack.merged_agent_kwargs(blackjack.config("booster-iauu"))["preset"] == "paper"
    geql_row = blackjack.config("booster-geql-iauu")
    assert blackjack.merged_agent_kwargs(geql_row)["preset"] == "geql"
    nchain = load_spec("nchain")
    assert [c.name for c in nchain.configs][:3] == ["tabular-iauu", "rmax", "tabular-uniform"]
    assert nchain.scale("paper").trials == 5000
    assert nchain.config("rmax").exploration is None


def test_grid_expands_and_round_trips_through_to_dict():
    spec = spec_from_dict(small_spec_dict())
    assert [c.name for c in spec.configs] == ["tabular-iauu", "tabular-uniform", "rmax"]
    again = spec_from_dict(json.loads(json.dumps(spec.to_dict())))
    assert again == spec and again.spec_hash(4) == spec.spec_hash(4)


def test_grid_gives_per_approximator_agent_kwargs():
    grid = {
        "approximators": ["tabular", "linear"],
        "explorations": ["iauu"],
        "agent_kwargs": {"tabular": {"rho": 0.5}},
    }
    spec = spec_from_dict(small_spec_dict(grid=grid))
    assert spec.merged_agent_kwargs(spec.config("tabular-iauu"))["rho"] == 0.5
    assert "rho" not in spec.merged_agent_kwargs(spec.config("linear-iauu"))
    with pytest.raises(ConfigError, match="not in the grid"):
        spec_from_dict(small_spec_dict(grid=dict(grid, agent_kwargs={"forest": {}})))


def test_hash_covers_results_but_not_trials_claims_or_prose():
    base = spec_from_dict(small_spec_dict())
    assert base.spec_hash(4) != base.spec_hash(5)
    assert base.spec_hash(4) != spec_from_dict(small_spec_dict(seed=8)).spec_hash(4)
    assert base.spec_hash(4) != spec_from_dict(
        small_spec_dict(agent_kwargs={"gamma": 0.9})
    ).spec_hash(4)
    prose = spec_from_dict(
        small_spec_dict(
            description="other words", claims=[], scales={"quick": {"trials": 99, "episodes": 4}}
        )
    )
    assert prose.spec_hash(4) == base.spec_hash(4)


def test_hash_covers_what_a_preset_resolves_to(monkeypatch):
    # A spec names its preset; if the preset's values change (a new release's defaults), the
    # results identity changes with them, so old results are refused instead of mixed in.
    from geql import presets

    spec = spec_from_dict(small_spec_dict())
    resolved = spec.resolved_parameters(spec.config("tabular-iauu"))
    # What differs from the declared defaults (Algorithm 1's): gamma does, epsilon0 does not.
    assert resolved["gamma"] == presets.GEQL["gamma"] and "epsilon0" not in resolved
    before = spec.spec_hash(4)
    monkeypatch.setitem(presets.GEQL, "epsilon0", 0.3)
    assert spec.resolved_parameters(spec.config("tabular-iauu"))["epsilon0"] == 0.3
    assert spec.spec_hash(4) != before


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"configs": [{"name": "x", "approximator": "deep"}]}, "approximator"),
        ({"configs": [{"name": "x", "approximator": "rmax", "exploration": "iauu"}]}, "rmax"),
        ({"configs": [{"name": "tabular-iauu", "approximator": "rmax"}]}, "unique"),
        (
            {"claims": [{"id": "c", "text": "t", "kind": "greater", "pairs": [["rmax", "nope"]]}]},
            "unknown configs",
        ),
        ({"claims": [{"id": "c", "text": "t", "kind": "better", "pairs": []}]}, "kind"),
        ({"scales": {"quick": {"trials": 0, "episodes": 4}}}, "trials >= 1"),
        ({"colour": "red"}, "unknown keys"),
        ({"seed": -1}, "seed"),
        (
            {"profile": {"key": "x", "configs": ["rmax"], "colors": {"rmax": "not-a-colour"}}},
            "not a colour",
        ),
        (
            {"profile": {"key": "x", "configs": ["rmax"], "colors": {"tabular-iauu": "red"}}},
            "does not draw",
        ),
    ],
)
def test_invalid_specs_are_refused_with_a_clear_message(changes, message):
    with pytest.raises(ConfigError, match=message):
        spec_from_dict(small_spec_dict(**changes))


def test_unknown_spec_name_lists_the_available_ones():
    with pytest.raises(ConfigError, match="blackjack"):
        load_spec("no-such-figure")


# -- store ------------------------------------------------------------------------------------


def columns(episodes, seed=0):
    rng = np.random.default_rng(seed)
    return {
        "return": rng.normal(size=episodes),
        "length": rng.integers(1, 9, size=episodes),
        "wall_time": rng.random(episodes),
        "final_elevation": rng.random(episodes),
        "elevation_profile": rng.random((episodes, 3)),
    }


def test_trial_round_trip_keeps_free_form_extra_columns(tmp_path):
    store = ResultStore(tmp_path / "run")
    written = columns(5)
    path = store.write_trial("a", 2, written, {"spec_hash": "h"})
    assert path == tmp_path / "run" / "a" / "trial-2.parquet"
    read = store.read_trial("a", 2, 5, "h")
    assert set(read) == set(written)
    for name, values in written.items():
        assert read[name].dtype == values.dtype and np.array_equal(read[name], values)
    assert not list(path.parent.glob(".*tmp")), "no temp file may stay behind"


@pytest.mark.parametrize("damage", ["truncate", "garbage", "flip", "rows", "hash", "column"])
def test_damaged_trial_files_are_detected_and_quarantined(tmp_path, damage):
    store = ResultStore(tmp_path)
    path = store.write_trial("a", 0, columns(8), {"spec_hash": "h"})
    episodes, spec_hash = 8, "h"
    if damage == "truncate":
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    elif damage == "garbage":
        path.write_bytes(b"not parquet at all")
    elif damage == "flip":
        data = bytearray(path.read_bytes())
        data[40] ^= 0xFF  # inside the first data page: only the CRC can notice
        path.write_bytes(bytes(data))
    elif damage == "rows":
        episodes = 9
    elif damage == "hash":
        spec_hash = "other"
    else:
        import pyarrow.parquet as pq

        table = pq.read_table(path).drop_columns(["wall_time"])
        pq.write_table(table, path)
    with pytest.raises(CorruptFileError):
        store.read_trial("a", 0, episodes, spec_hash)
    assert store.check_trial("a", 0, episodes, spec_hash) == "corrupt"
    assert not path.exists() and path.with_name(path.name + ".corrupt").exists()
    assert store.check_trial("a", 0, episodes, spec_hash) == "missing"


def test_manifest_hash_mismatch_is_refused_and_force_moves_aside(tmp_path):
    run_dir = tmp_path / "run"
    store = ResultStore(run_dir)
    store.prepare({"spec_hash": "one", "trials": 2, "episodes": 3, "configs": []})
    store.write_trial("a", 0, columns(3), {"spec_hash": "one"})
    with pytest.raises(ConfigError, match="--force"):
        store.prepare({"spec_hash": "two", "trials": 2, "episodes": 4, "configs": []})
    backup = store.prepare(
        {"spec_hash": "two", "trials": 2, "episodes": 4, "configs": []}, force=True
    )
    assert backup is not None and (backup / "a" / "trial-0.parquet").exists()
    assert json.loads((backup / "manifest.json").read_text())["spec_hash"] == "one"
    assert store.read_manifest()["spec_hash"] == "two"


def test_same_hash_keeps_the_larger_trial_count(tmp_path):
    store = ResultStore(tmp_path)
    store.prepare({"spec_hash": "h", "trials": 5, "episodes": 3, "configs": ["five"]})
    store.prepare({"spec_hash": "h", "trials": 2, "episodes": 3, "configs": ["two"]})
    assert store.read_manifest()["trials"] == 5 and store.read_manifest()["configs"] == ["five"]


def test_unreadable_manifest_is_reported(tmp_path):
    (tmp_path / "manifest.json").write_text("{not json")
    with pytest.raises(CorruptFileError, match="--force"):
        ResultStore(tmp_path).prepare({"spec_hash": "h", "trials": 1, "episodes": 1})


# -- statistics and claims --------------------------------------------------------------------


def test_running_average_is_the_mean_of_episodes_one_to_t():
    returns = np.array([[1.0, 3.0, 5.0], [0.0, 0.0, 3.0]])
    assert np.allclose(running_average(returns), [[1.0, 2.0, 3.0], [0.0, 0.0, 1.0]])
    mean, se = mean_and_stderr(running_average(returns))
    assert np.allclose(mean, [0.5, 1.0, 2.0])
    assert np.allclose(se, np.std(running_average(returns), axis=0, ddof=1) / math.sqrt(2))


def test_welch_matches_scipy_and_handles_constant_samples():
    from scipy import stats

    rng = np.random.default_rng(3)
    a, b = rng.normal(0, 1, 40), rng.normal(0.5, 2, 25)
    expected = stats.ttest_ind(a, b, equal_var=False)
    got = welch_test(a, b)
    assert math.isclose(got.p, expected.pvalue) and math.isclose(got.t, expected.statistic)
    assert welch_test(np.ones(5), np.ones(5)).p == 1.0
    assert welch_test(np.ones(5), np.zeros(5)).p == 0.0
    assert math.isnan(welch_test(np.ones(1), np.zeros(5)).p)
    assert paired_test(np.arange(5.0) + 1, np.arange(5.0)).p == 0.0


def test_tests_on_nearly_constant_samples_do_not_warn():
    import warnings

    # Returns equal up to rounding (every trial ended at the same policy): scipy warns that its
    # moments lose precision; the tests say nothing, and still tell different means apart.
    flat = np.full(6, 0.1) + np.array([0, 1, 0, 0, 1, 0]) * 1e-17
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert welch_test(flat, np.linspace(-1.0, -0.9, 6)).p < 1e-6
        assert welch_test(flat, flat + 0.2).p < 0.05
        paired_test(flat, flat[::-1])


def metrics_for(means, trials=200, episodes=20, seed=0):
    rng = np.random.default_rng(seed)
    return {
        name: trial_metrics(rng.normal(mu, 1.0, size=(trials, episodes)), 5)
        for name, mu in means.items()
    }


def test_claim_kinds_decide_correctly_on_clear_data():
    metrics = metrics_for({"good": 1.0, "bad": 0.0, "bad2": 0.0})
    greater = ClaimSpec("g", "good beats bad", "greater", pairs=(("good", "bad"),))
    assert evaluate_claim(greater, metrics).holds is True
    reverse = ClaimSpec("r", "bad beats good", "greater", pairs=(("bad", "good"),))
    assert evaluate_claim(reverse, metrics).holds is False
    same = ClaimSpec("s", "no difference", "no_difference", pairs=(("bad", "bad2"),))
    assert evaluate_claim(same, metrics).holds is True
    differ = ClaimSpec("d", "no difference", "no_difference", pairs=(("good", "bad"),))
    assert evaluate_claim(differ, metrics).holds is False
    flat = ClaimSpec("l", "learns", "learns", configs=("good",))
    assert evaluate_claim(flat, metrics).holds is False  # stationary returns: no learning
    rising = np.tile(np.linspace(0, 1, 20), (50, 1)) + np.random.default_rng(1).normal(
        0, 0.1, (50, 20)
    )
    assert evaluate_claim(flat, {"good": trial_metrics(rising, 5)}).holds is True
    assert evaluate_claim(greater, {"good": metrics["good"]}).holds is None
    # A batch learner: a random-tie policy until its first retrain at episode 50, then a fixed
    # policy that learns nothing more. Comparing with the first block passes by construction;
    # comparing with the block after the first retrain does not.
    noise = np.random.default_rng(2).normal(0, 0.1, (30, 200))
    batch = np.where(np.arange(200) < 50, -1.0, -0.5) + noise
    naive = ClaimSpec("b", "batch learns", "learns", configs=("batch",))
    assert evaluate_claim(naive, {"batch": trial_metrics(batch, 50)}).holds is True
    after = ClaimSpec("b", "batch learns", "learns", configs=("batch",), from_episode=50)
    assert evaluate_claim(after, {"batch": trial_metrics(batch, 50)}).holds is False
    assert evaluate_claim(after, {"batch": trial_metrics(batch[:, :120], 50)}).holds is None
    # "Reaching positive reward": a one-sample test of the last block's mean against 0.
    positive = ClaimSpec("p", "positive", "positive", configs=("good",), metric="last_mean")
    assert evaluate_claim(positive, metrics).holds is True
    assert evaluate_claim(positive, {"good": metrics["bad"]}).holds is False
    barely = metrics_for({"good": 0.02}, trials=5)  # positive, but not significantly
    assert evaluate_claim(positive, barely).holds is False
    with pytest.raises(ConfigError, match="'positive' takes 'configs'"):
        validate_claim(
            SimpleNamespace(name="x", configs=[SimpleNamespace(name="good")]),
            ClaimSpec("p", "positive", "positive", pairs=(("good", "bad"),)),
        )


def test_styles_follow_the_paper_legend_and_plot_writes_a_png(tmp_path):
    booster = style_for(ConfigSpec("booster-iauu", "booster", "iauu"))
    linear = style_for(ConfigSpec("linear-uniform", "linear", "uniform"))
    assert (booster.color, booster.linestyle, booster.band) == ("red", "-", True)
    assert (linear.color, linear.linestyle, linear.band) == ("black", "--", False)
    custom = style_for(ConfigSpec("rmax", "rmax", None, linestyle=":", band=True))
    assert custom.linestyle == ":" and custom.band
    curve = (np.linspace(0, 1, 10), np.full(10, 0.1))
    path = plot_running_average(
        {"booster-iauu": curve, "linear-uniform": curve},
        {"booster-iauu": booster, "linear-uniform": linear},
        tmp_path / "f.png",
        "Toy",
    )
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_step_profile_averages_values_relative_to_the_start_per_block():
    from geql.experiments.stats import step_profile

    # 2 trials x 4 episodes: episode e climbs e units per step, starting from 10.
    per_step = np.empty((2, 4), dtype=object)
    for trial in range(2):
        for episode in range(4):
            per_step[trial, episode] = 10.0 + episode * np.arange(3 + episode)
    blocks = step_profile(per_step, 2)
    assert [(first, last) for first, last, _ in blocks] == [(1, 2), (3, 4)]
    np.testing.assert_allclose(blocks[0][2], [0.0, 0.5, 1.0, 3.0])  # step 3: episode 2 only
    np.testing.assert_allclose(blocks[1][2], [0.0, 2.5, 5.0, 7.5, 10.0, 15.0])


def test_the_vectorised_bootstrap_agrees_with_rliables():
    """Same point estimates as rliable's functions; intervals within bootstrap noise of
    rliable's own get_interval_estimates (both with 2,000 resamples)."""
    from rliable import library as rly
    from rliable import metrics as rly_metrics

    from geql.experiments.robust import REPS, _improvement, _iqm, bootstrap_interval

    data = np.random.default_rng(3)
    x = data.normal(1.0, 1.0, (12, 2))
    y = np.round(data.normal(0.5, 1.0, (9, 2)), 1)  # ties within y
    rng = np.random.default_rng(0)
    np.random.seed(0)
    mine = bootstrap_interval((x,), _iqm, REPS, rng)[:, 0]
    _, theirs = rly.get_interval_estimates(
        {"x": x}, lambda s: np.array([rly_metrics.aggregate_iqm(s)]), reps=REPS
    )
    np.testing.assert_allclose(mine, theirs["x"][:, 0], atol=0.08)
    one = _iqm(x[None])[0, 0]
    assert one == pytest.approx(rly_metrics.aggregate_iqm(x), rel=1e-12)
    both = (x[None], y[None])
    assert _improvement(*both)[0, 0] == pytest.approx(
        rly_metrics.probability_of_improvement(x, y), rel=1e-12
    )
    assert _improvement(x[None], x[None])[0, 0] == 0.5
    mine = bootstrap_interval((x, y), _improvement, REPS, rng)[:, 0]
    _, theirs = rly.get_interval_estimates(
        {"p": (x, y)}, rly_metrics.probability_of_improvement, reps=500
    )
    np.testing.assert_allclose(mine, theirs["p"][:, 0], atol=0.06)


def test_robust_statistics_come_from_rliable_and_are_reproducible():
    from scipy.stats import trim_mean

    from geql.experiments.robust import robust_stats

    metrics = metrics_for({"good": 1.0, "bad": 0.0}, trials=40)
    stats = robust_stats(metrics, [("good", "bad"), ("bad", "good")], seed=7)
    good = stats.iqm_run["good"]
    assert good.value == pytest.approx(trim_mean(metrics["good"].run_mean, 0.25))
    assert good.low < good.value < good.high
    assert stats.iqm_run["bad"].high < good.low  # clearly separated data, separated intervals
    assert stats.improvement[("good", "bad")].value > 0.95
    assert stats.improvement[("bad", "good")].value < 0.05
    fraction, ci = stats.profiles["good"]
    assert np.all(np.diff(fraction) <= 0) and fraction[0] == 1.0 and fraction[-1] == 0.0
    assert ci.shape == (2, len(stats.taus))
    again = robust_stats(metrics, [("good", "bad"), ("bad", "good")], seed=7)
    assert again.iqm_run == stats.iqm_run and again.improvement == stats.improvement
    assert robust_stats(metrics_for({"one": 0.0}, trials=1), [], seed=7) is None
