"""Step budgets and the games axis, run and reported with a fake trial function in-process."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_experiments_fakes import fake_step_trial

from geql.errors import ConfigError
from geql.experiments.report import SUMMARY, WALLCLOCK_FIGURE, validate_summary, write_report
from geql.experiments.report.load import load_run
from geql.experiments.report.steps import running_return, step_grid, wall_clock
from geql.experiments.runner import make_plan, run_experiment
from geql.experiments.specs import load_spec, spec_from_dict
from geql.experiments.store import ResultStore


class InProcess:
    """A backend that runs each task at once in this process (the runner's logic, no pool)."""

    capacity = 2

    def __init__(self) -> None:
        self.done: list[tuple[Any, Any]] = []

    def submit(self, key: Any, fn: Any, *args: Any) -> None:
        self.done.append((key, fn(*args)))

    def wait_some(self) -> list[tuple[Any, Any]]:
        done, self.done = self.done, []
        return done

    def close(self) -> None:
        pass


def games_spec(**changes: Any):
    data = {
        "name": "toy-games",
        "title": "Toy games",
        "seed": 5,
        "last_k": 4,
        "compute": True,
        "reference_label": "a published agent",
        "scales": {"quick": {"trials": 3, "steps": 60}},
        "games": [
            {"name": "short", "env_id": "geql/NChain-v0", "reference": 2.0, "label": "Short"},
            {"name": "long", "env_id": "geql/Blackjack-v0", "reference": 8.0},
        ],
        "configs": [
            {"name": "rmax", "approximator": "rmax"},
            {"name": "tab", "approximator": "tabular", "exploration": "uniform"},
        ],
        "claims": [
            {
                "id": "c",
                "text": "rmax wins",
                "kind": "greater",
                "pairs": [["short.rmax", "short.tab"]],
            }
        ],
    }
    data.update(changes)
    return spec_from_dict(data)


def test_a_step_budget_runs_ragged_trials_and_resumes(tmp_path) -> None:
    spec = games_spec()
    plan = make_plan(spec, "quick")
    assert plan.episodes is None and plan.steps == 60 and plan.budget == "60 env steps"
    jobs = plan.jobs()
    assert {j.env_id for j in jobs} == {"geql/NChain-v0", "geql/Blackjack-v0"}
    assert all(j.steps == 60 and j.episodes is None for j in jobs)
    assert len({j.spawn_key for j in jobs}) == len(jobs) == 12
    run = tmp_path / "run"
    summary = run_experiment(plan, run, InProcess(), trial_fn=fake_step_trial, progress=False)
    assert summary.completed == 12 and not summary.failed
    store = ResultStore(run)
    rows = {
        (c.name, t): store.read_trial(c.name, t, None, plan.spec_hash, 60)
        for c in spec.configs
        for t in range(3)
    }
    lengths = {len(r["return"]) for r in rows.values()}
    assert len(lengths) > 1, "trials must hold however many episodes their steps took"
    assert all(r["length"].sum() >= 60 for r in rows.values())
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["steps"] == 60 and manifest["episodes"] is None
    assert manifest["results_identity"]["steps"] == 60
    # A resume finds every trial done; one deleted trial is recomputed, identically.
    before = rows[("long.tab", 1)]["return"]
    store.trial_path("long.tab", 1).unlink()
    again = run_experiment(plan, run, InProcess(), trial_fn=fake_step_trial, progress=False)
    assert again.completed == 1 and again.skipped == 11
    after = store.read_trial("long.tab", 1, None, plan.spec_hash, 60)["return"]
    assert np.array_equal(before, after)
    # Another budget is another spec hash: refused, as another episode count is.
    with pytest.raises(ConfigError, match="steps=60"):
        run_experiment(
            make_plan(spec, "quick", steps=90), run, InProcess(), trial_fn=fake_step_trial
        )


def test_a_trial_file_of_another_budget_is_not_read_as_this_one(tmp_path) -> None:
    spec = games_spec()
    plan = make_plan(spec, "quick")
    run = tmp_path / "run"
    run_experiment(plan, run, InProcess(), trial_fn=fake_step_trial, progress=False)
    store = ResultStore(run)
    assert store.check_trial("short.rmax", 0, None, plan.spec_hash, 60) == "ok"
    # Read as an episode budget, or under another step budget, the file is refused.
    assert store.check_trial("short.rmax", 1, 5, plan.spec_hash) == "corrupt"
    assert store.check_trial("short.rmax", 2, None, plan.spec_hash, 61) == "corrupt"


def test_the_report_has_step_curves_per_game_tables_and_the_iqm_over_games(tmp_path) -> None:
    spec = games_spec()
    run = tmp_path / "run"
    run_experiment(
        make_plan(spec, "quick"), run, InProcess(), trial_fn=fake_step_trial, progress=False
    )
    report = write_report(run)
    text = report.report_path.read_text()
    assert "3 trials x 60 env steps per config; 2 games" in text
    assert "mean return of the last 4 episodes it had finished by step s" in text
    assert "**Short** (`geql/NChain-v0`) (a published agent: 2)" in text
    assert "## Aggregate over games" in text
    assert (run / WALLCLOCK_FIGURE).is_file() and report.figure_path.is_file()
    assert report.claims[0].holds is True  # rmax's returns are twice tab's
    summary = json.loads((run / SUMMARY).read_text())
    assert validate_summary(summary) == []
    assert summary["steps"] == 60 and [g["name"] for g in summary["games"]] == ["short", "long"]
    aggregate = summary["aggregate"]
    assert set(aggregate) == {"rmax", "tab"} and aggregate["rmax"]["runs"] == 3
    # The aggregate is rliable's IQM of last-k returns / reference, over both games' runs.
    loaded = load_run(run)
    scores = []
    for game, reference in (("short", 2.0), ("long", 8.0)):
        for r in loaded.results[f"{game}.rmax"].ragged["return"]:
            scores.append(r[-4:].mean() / reference)
    scores = np.sort(scores)
    assert aggregate["rmax"]["IQM"]["value"] == pytest.approx(scores[1:5].mean())
    low, high = aggregate["rmax"]["IQM"]["low"], aggregate["rmax"]["IQM"]["high"]
    assert low <= aggregate["rmax"]["IQM"]["value"] <= high
    # CPU seconds per trial: the sum of the episodes' CPU time.
    compute = {row["config"]: row for row in summary["compute"]}
    cpu = compute["short.rmax"]["cpu_seconds"]["mean"]
    expected = np.mean([len(r) * 0.0008 for r in loaded.results["short.rmax"].ragged["return"]])
    assert cpu == pytest.approx(expected)
    # Welch tests compare configs within a game only.
    assert "| short.rmax | long." not in text and "| short.rmax | short.tab |" in text


def test_running_return_and_wall_clock_on_the_step_grid() -> None:
    grid = np.array([1, 2, 3, 5, 9, 10])
    returns, lengths = np.array([1.0, 3.0, 5.0]), np.array([2, 3, 5])  # ends at 2, 5, 10
    value = running_return(returns, lengths, grid, k=2)
    assert np.isnan(value[0])
    assert value[1:].tolist() == [1.0, 1.0, 2.0, 2.0, 4.0]
    clock = wall_clock(lengths, np.array([2.0, 3.0, 5.0]), grid)
    assert clock.tolist() == [1.0, 2.0, 3.0, 5.0, 9.0, 10.0]
    assert step_grid(5_000_000)[-1] == 5_000_000 and len(step_grid(5_000_000)) == 200
    assert step_grid(3).tolist() == [1, 2, 3]


def test_a_games_spec_round_trips_through_its_manifest(tmp_path) -> None:
    spec = games_spec()
    again = spec_from_dict(json.loads(json.dumps(spec.to_dict())))
    assert again == spec and again.spec_hash(None, 60) == spec.spec_hash(None, 60)
    assert spec.spec_hash(None, 60) != games_spec(seed=6).spec_hash(None, 60)
    identity = spec.results_identity(None, 60)
    assert identity["configs"][2]["game"] == "long"
    assert identity["configs"][2]["env_id"] == "geql/Blackjack-v0"


def test_the_minatar_spec_names_the_five_games_and_the_published_returns() -> None:
    from geql.envs.minatar import PUBLISHED_DQN_RETURNS

    spec = load_spec("minatar")
    assert {g.env_id: g.reference for g in spec.games} == PUBLISHED_DQN_RETURNS
    assert spec.scales["paper"].steps == 5_000_000 and spec.last_k == 100
    # A smoke run that DQN trains in (after its 5,000 learning_starts) and that stays minutes.
    quick = spec.scales["quick"]
    assert quick.steps == 10_000 and quick.trials == 2 and quick.episodes is None
    assert spec.env_kwargs == {} and spec.compute
    assert len(spec.configs) == 5 * len({c.base_name() for c in spec.configs})


def test_the_cli_takes_a_step_budget_and_says_so(tmp_path, capsys) -> None:
    from geql.cli import main

    path = tmp_path / "toy.toml"
    path.write_text(
        'name = "toy"\ntitle = "Toy"\nseed = 1\nenv_id = "geql/NChain-v0"\n'
        "[scales.quick]\ntrials = 2\nepisodes = 3\n"
        '[[configs]]\nname = "r"\napproximator = "rmax"\n'
    )
    out = tmp_path / "out"
    assert main(["run", str(path), "--steps", "500", "--dry-run", "--out", str(out)]) == 0
    assert "2 trials x 500 env steps" in capsys.readouterr().out
    code = main(["run", str(path), "--steps", "5", "--episodes", "2", "--out", str(out)])
    assert code == 2 and "not both" in capsys.readouterr().err
    assert not Path(out).exists()


def test_a_config_may_name_its_own_featurizer(tmp_path) -> None:
    """A featurizer study in one spec: the config's featurizer over the spec's, in its trials'
    jobs and in the results identity (a spec naming none keeps its hash)."""
    pytest.importorskip("minatar")
    from geql.experiments.trials import run_trial

    configs = [
        {"name": "flat", "approximator": "booster", "exploration": "uniform"},
        {
            "name": "coords",
            "approximator": "booster",
            "exploration": "uniform",
            "featurizer": "minatar-coords",
        },
    ]
    games = [{"name": "breakout", "env_id": "MinAtar/Breakout-v0", "reference": 10.0}]
    scales = {"quick": {"trials": 1, "steps": 40}}
    spec = games_spec(
        configs=configs, games=games, scales=scales, claims=[], featurizer="minatar-flat"
    )
    plan = make_plan(spec, "quick")
    by_config = {job.config: job for job in plan.jobs()}
    assert by_config["breakout.flat"].featurizer == "minatar-flat"
    assert by_config["breakout.coords"].featurizer == "minatar-coords"
    identity = spec.results_identity(None, 40)["configs"]
    assert "featurizer" not in identity[0] and identity[1]["featurizer"] == "minatar-coords"
    assert spec_from_dict(json.loads(json.dumps(spec.to_dict()))) == spec
    columns = run_trial(by_config["breakout.coords"])
    assert columns["length"].sum() >= 40
    with pytest.raises(ConfigError, match="config 'breakout.coords': unknown featurizer 'nope'"):
        games_spec(
            configs=[{**configs[1], "featurizer": "nope"}], games=games, scales=scales, claims=[]
        )
