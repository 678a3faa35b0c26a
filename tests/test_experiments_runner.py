"""The runner and local backend with a fake trial function injected (no real agents needed)."""

from __future__ import annotations

import functools
import json
import re
from pathlib import Path

import numpy as np
import pytest
from test_experiments_fakes import fake_trial, flaky_trial

from geql.errors import ConfigError
from geql.experiments.backends import LocalBackend
from geql.experiments.report import SUMMARY, validate_summary, write_report
from geql.experiments.runner import make_plan, run_chunk, run_experiment
from geql.experiments.specs import spec_from_dict
from geql.experiments.store import ResultStore

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"


def toy_spec(seed=11):
    return spec_from_dict(
        {
            "name": "toy",
            "title": "Toy",
            "env_id": "geql/NChain-v0",
            "seed": seed,
            "last_k": 3,
            "scales": {"quick": {"trials": 6, "episodes": 10}},
            "grid": {"approximators": ["tabular"], "explorations": ["iauu", "uniform"]},
            "configs": [{"name": "rmax", "approximator": "rmax"}],
            "claims": [
                {
                    "id": "r",
                    "text": "RMax wins",
                    "kind": "greater",
                    "pairs": [["rmax", "tabular-iauu"], ["rmax", "tabular-uniform"]],
                },
                {
                    "id": "u",
                    "text": "uniform wins",
                    "kind": "greater",
                    "pairs": [["tabular-uniform", "tabular-iauu"]],
                },
            ],
        }
    )


def returns_of(run_dir, spec, trials, episodes):
    store = ResultStore(run_dir)
    h = spec.spec_hash(episodes)
    return {
        (c.name, t): store.read_trial(c.name, t, episodes, h)["return"]
        for c in spec.configs
        for t in range(trials)
    }


@pytest.fixture(scope="module")
def backend():
    pool = LocalBackend(workers=2)
    yield pool
    pool.close()


def test_jobs_have_independent_seeds_from_config_and_trial_index():
    jobs = make_plan(toy_spec(), "quick").jobs()
    assert len(jobs) == 18 and len({j.spawn_key for j in jobs}) == 18
    job = jobs[4]
    expected = np.random.SeedSequence(entropy=11, spawn_key=job.spawn_key)
    assert job.seed_sequence().generate_state(4).tolist() == expected.generate_state(4).tolist()
    more = make_plan(toy_spec(), "quick", trials=20).jobs()
    same = [j for j in more if j.spawn_key == job.spawn_key]
    assert same == [job], "a trial must not depend on the total trial count"


def test_run_chunk_reports_errors_without_stopping_other_trials(tmp_path):
    jobs = make_plan(toy_spec(), "quick").jobs()[:5]
    assert (jobs[3].config, jobs[3].trial) == ("tabular-iauu", 1)
    outcomes = run_chunk(functools.partial(flaky_trial, str(tmp_path), "always"), jobs)
    assert [o.error is None for o in outcomes] == [True, True, True, False, True]
    assert "always fails" in outcomes[3].error and outcomes[4].columns is not None

    def short(job):
        return {"return": np.zeros(2), "length": np.zeros(2), "wall_time": np.zeros(2)}

    outcomes = run_chunk(short, jobs[:1])
    assert "rows" in outcomes[0].error and outcomes[0].columns is None


def test_results_do_not_depend_on_workers_chunking_or_order(tmp_path, backend):
    plan = make_plan(toy_spec(), "quick")
    one = LocalBackend(workers=1)
    try:
        first = run_experiment(
            plan, tmp_path / "a", one, progress=False, trial_fn=fake_trial, target_task_seconds=0.0
        )
    finally:
        one.close()
    second = run_experiment(
        plan, tmp_path / "b", backend, progress=False, trial_fn=fake_trial, target_task_seconds=10.0
    )
    assert first.completed == second.completed == 18 and not first.failed
    assert second.tasks < first.tasks, "a long target must batch trials into fewer tasks"
    a = returns_of(tmp_path / "a", plan.spec, 6, 10)
    b = returns_of(tmp_path / "b", plan.spec, 6, 10)
    assert all(a[k].tobytes() == b[k].tobytes() for k in a)
    assert len({v.tobytes() for v in a.values()}) == 18


def test_rerun_skips_done_trials_and_more_trials_only_adds(tmp_path, backend):
    plan = make_plan(toy_spec(), "quick", trials=3)
    run_dir = tmp_path / "run"
    assert (
        run_experiment(plan, run_dir, backend, progress=False, trial_fn=fake_trial).completed == 9
    )
    before = returns_of(run_dir, plan.spec, 3, 10)
    again = run_experiment(plan, run_dir, backend, progress=False, trial_fn=fake_trial)
    assert (again.completed, again.skipped) == (0, 9)
    bigger = make_plan(toy_spec(), "quick", trials=5)
    more = run_experiment(bigger, run_dir, backend, progress=False, trial_fn=fake_trial)
    assert (more.completed, more.skipped) == (6, 9)
    after = returns_of(run_dir, plan.spec, 3, 10)
    assert all(before[k].tobytes() == after[k].tobytes() for k in before)
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert manifest["trials"] == 5 and manifest["configs"][1]["spawn_keys"][4] == [1, 4]


def test_changed_spec_is_refused_unless_forced(tmp_path, backend):
    run_dir = tmp_path / "run"
    run_experiment(
        make_plan(toy_spec(), "quick", trials=1),
        run_dir,
        backend,
        progress=False,
        trial_fn=fake_trial,
    )
    changed = make_plan(toy_spec(seed=12), "quick", trials=1)
    with pytest.raises(ConfigError, match="spec hash"):
        run_experiment(changed, run_dir, backend, progress=False, trial_fn=fake_trial)
    forced = run_experiment(
        changed, run_dir, backend, progress=False, trial_fn=fake_trial, force=True
    )
    assert forced.backup is not None and forced.backup.exists() and forced.completed == 3


@pytest.mark.parametrize("mode", ["raise", "crash"])
def test_transient_failures_and_worker_crashes_are_retried(tmp_path, backend, mode):
    plan = make_plan(toy_spec(), "quick", trials=3)
    trial_fn = functools.partial(flaky_trial, str(tmp_path), mode)
    summary = run_experiment(plan, tmp_path / "run", backend, progress=False, trial_fn=trial_fn)
    assert summary.completed == 9 and not summary.failed
    assert not (tmp_path / "run" / "failures.json").exists()
    expected = fake_trial(plan.jobs()[3])["return"]
    got = returns_of(tmp_path / "run", plan.spec, 3, 10)[("tabular-iauu", 1)]
    assert got.tobytes() == expected.tobytes()


def test_permanent_failures_are_recorded_not_dropped(tmp_path, backend):
    plan = make_plan(toy_spec(), "quick", trials=3)
    trial_fn = functools.partial(flaky_trial, str(tmp_path), "always")
    summary = run_experiment(
        plan, tmp_path / "run", backend, progress=False, retries=1, trial_fn=trial_fn
    )
    assert summary.completed == 8
    assert [(f["config"], f["trial"], f["attempts"]) for f in summary.failed] == [
        ("tabular-iauu", 1, 2)
    ]
    recorded = json.loads((tmp_path / "run" / "failures.json").read_text())
    assert "always fails" in recorded[0]["error"]
    report = write_report(tmp_path / "run")
    text = report.report_path.read_text()
    assert "FAILED tabular-iauu trial 1" in text and "1 trial(s) missing" in text
    # Once the cause is gone, a re-run computes the trial and clears the record.
    healed = run_experiment(plan, tmp_path / "run", backend, progress=False, trial_fn=fake_trial)
    assert healed.completed == 1 and not (tmp_path / "run" / "failures.json").exists()


def test_report_checks_claims_on_fake_data(tmp_path, backend):
    plan = make_plan(toy_spec(), "quick", trials=20)
    run_experiment(plan, tmp_path / "run", backend, progress=False, trial_fn=fake_trial)
    summary = write_report(tmp_path / "run")
    verdicts = {c.claim.id: c.holds for c in summary.claims}
    assert verdicts == {"r": True, "u": False}
    text = summary.report_path.read_text()
    assert "running-average.png" in text and "| rmax | 20 |" in text
    # These stand-in trials record no CPU time: the compute table says so instead of guessing.
    compute = text.split("## Compute")[1].split("\n## ")[0]
    row = next(line for line in compute.splitlines() if line.startswith("| rmax |"))
    assert row.strip("|").split("|")[3].strip() == "n/a", row
    assert (tmp_path / "run" / "running-average.png").stat().st_size > 1000
    assert summary.trials_loaded == summary.trials_expected == 60


def test_report_writes_a_summary_with_the_committed_summaries_schema(tmp_path, backend):
    plan = make_plan(toy_spec(), "quick", trials=4)
    run_experiment(plan, tmp_path / "run", backend, progress=False, trial_fn=fake_trial)
    write_report(tmp_path / "run")
    summary = json.loads((tmp_path / "run" / SUMMARY).read_text())
    assert validate_summary(summary) == []
    spec = toy_spec()
    returns = returns_of(tmp_path / "run", spec, 4, 10)
    rmax = next(row for row in summary["final"] if row["config"] == "rmax")
    per_trial = [np.mean(returns["rmax", t]) for t in range(4)]
    assert rmax["trials"] == 4
    assert rmax["whole_run"]["mean"] == pytest.approx(np.mean(per_trial))
    assert rmax["whole_run"]["stderr"] == pytest.approx(np.std(per_trial, ddof=1) / 2)
    assert [c["verdict"] for c in summary["claims"]] == ["holds", "does not hold"]
    assert summary["provenance"]["spec_hash"] == spec.spec_hash(10)
    assert summary["provenance"]["scale"] == "quick"
    # The committed reports' summaries (parsed from their report.md) have the same schema, so
    # the script that builds the docs' tables reads a fresh run's summary as it reads them.
    committed = sorted(RESULTS.glob("*/summary.json"))
    assert len(committed) == len(list(RESULTS.glob("*/report.md"))) > 0
    for path in committed:
        assert validate_summary(json.loads(path.read_text())) == [], path


def test_force_never_moves_aside_a_folder_another_run_is_filling(tmp_path, backend):
    run_dir = tmp_path / "run"
    run_experiment(
        make_plan(toy_spec(), "quick", trials=1),
        run_dir,
        backend,
        progress=False,
        trial_fn=fake_trial,
    )
    before = sorted(p.relative_to(run_dir) for p in run_dir.rglob("*"))
    other = make_plan(toy_spec(), "quick", trials=1, episodes=7)  # another spec hash: needs --force
    with ResultStore(run_dir).lock():  # a run in progress holds the lock
        with pytest.raises(ConfigError, match="another geql run"):
            run_experiment(other, run_dir, backend, progress=False, force=True, trial_fn=fake_trial)
    assert sorted(p.relative_to(run_dir) for p in run_dir.rglob("*")) == before
    assert not list(tmp_path.glob("run.backup-*"))
    summary = run_experiment(
        other, run_dir, backend, progress=False, force=True, trial_fn=fake_trial
    )
    assert summary.backup is not None and summary.completed == 3


def test_a_second_writer_on_the_same_folder_is_refused(tmp_path, backend):
    plan = make_plan(toy_spec(), "quick", trials=1)
    store = ResultStore(tmp_path / "run")
    with store.lock():
        with pytest.raises(ConfigError, match="another geql run"):
            run_experiment(plan, tmp_path / "run", backend, progress=False, trial_fn=fake_trial)
    assert (
        run_experiment(
            plan, tmp_path / "run", backend, progress=False, trial_fn=fake_trial
        ).completed
        == 3
    )


def test_trials_record_their_software_and_the_report_names_it(tmp_path, backend):
    plan = make_plan(toy_spec(), "quick", trials=2)
    run_dir = tmp_path / "run"
    run_experiment(plan, run_dir, backend, progress=False, trial_fn=fake_trial)
    store, h = ResultStore(run_dir), plan.spec_hash
    _, identity = store.read_trial_record("rmax", 0, 10, h)
    assert identity["environment"]["numpy"] == np.__version__
    software = next(line for line in report_lines(run_dir) if line.startswith("- software:"))
    assert f"numpy {np.__version__}" in software and "environments" not in software
    assert re.search(r", \d+ CPUs(, flags [0-9a-f]{8})?$", software), software  # the host

    # One trial from another install, one written before trials recorded it: both named.
    columns, identity = store.read_trial_record("rmax", 1, 10, h)
    identity["environment"]["numpy"] = "0.0.test"
    meta = {k: v for k, v in identity.items() if k not in ("config", "trial", "columns")}
    store.write_trial("rmax", 1, columns, meta)
    columns, identity = store.read_trial_record("tabular-iauu", 0, 10, h)
    meta = {k: v for k, v in identity.items() if k not in ("config", "trial", "columns")}
    del meta["environment"]
    store.write_trial("tabular-iauu", 0, columns, meta)
    software = next(line for line in report_lines(run_dir) if line.startswith("- software:"))
    assert "**3 environments**" in software, software
    assert "numpy 0.0.test" in software and "(1 trials)" in software
    assert "not recorded (1 trials)" in software
    assert f"numpy {np.__version__}" in software and "(4 trials)" in software


def report_lines(run_dir):
    return write_report(run_dir).report_path.read_text().splitlines()
