"""geql tune's outputs: the preset as the best trial, CPU time, a cheap rerun, --dry-run."""

from __future__ import annotations

import functools
import json
import sys
from pathlib import Path

import pytest

from geql.cli import build_parser, main
from geql.tuning import build_space, tune
from geql.tuning.report import render

pytest.importorskip("optuna")
sys.path.insert(0, str(Path(__file__).parent))
import tune_fakes  # noqa: E402

DEPTHS = {"approximator": {"max_depth": {"choices": [2, 3]}}}


def _runs(log: Path) -> int:
    return len(log.read_text().splitlines()) if log.exists() else 0


def _tiny(tmp_path: Path, log: Path, seed_fn, *extra, **kwargs):
    options = {"trials": 3, "seeds": 2, "budget": 10, "eval_seeds": 2, "space": DEPTHS}
    return tune(
        "CartPole-v1", out=tmp_path / "run", progress=False, workers=1,
        seed_fn=functools.partial(seed_fn, str(log), *extra), **(options | kwargs),
    )  # fmt: skip


def test_when_the_preset_is_best_the_report_says_so_and_trains_it_once(tmp_path) -> None:
    log = tmp_path / "log"
    base = json.dumps(build_space("booster", "uniform", "geql", DEPTHS).base)
    result = _tiny(tmp_path, log, tune_fakes.preset_best, base)
    evaluation = result.evaluation
    assert result.best_trial == 0 and evaluation["tuned_is_preset"] is True
    assert evaluation["tuned"] == evaluation["defaults"] and evaluation["welch"] is None
    held_out = [line for line in log.read_text().splitlines() if '"seed": 0' in line]
    assert len(held_out) == 1  # the preset on seed 0, once: not again as "tuned"
    report = result.report.read_text()
    assert "Tuned = the preset: the search found nothing better on the tuning seeds" in report
    assert "| tuned (trial" not in report and "Welch" not in report
    summary = json.loads(result.summary.read_text())
    assert [t["preset"] for t in summary["trials"]].count(True) == 1
    assert "| 0 (preset) |" in report


def test_the_cli_says_when_tuned_is_the_preset(tmp_path, monkeypatch, capsys) -> None:
    import geql.tuning

    base = json.dumps(build_space("booster", "uniform", "geql").base)
    fake = functools.partial(tune_fakes.preset_best, "", base)
    monkeypatch.setattr(geql.tuning, "tune", functools.partial(tune, seed_fn=fake))
    argv = ["tune", "CartPole-v1", "--trials", "2", "--seeds", "1", "--budget", "10",
            "--eval-seeds", "2", "--workers", "1", "--out", str(tmp_path / "run")]  # fmt: skip
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "tuned = the preset: the search found nothing better on the tuning seeds" in printed
    assert "held-out preset" in printed and "Welch" not in printed


def test_a_better_trial_is_compared_with_the_preset(tmp_path) -> None:
    result = _tiny(tmp_path, tmp_path / "log", tune_fakes.by_depth)
    assert result.best_params["max_depth"] == 3  # by_depth: deeper is better
    assert result.evaluation["tuned_is_preset"] is False
    report = result.report.read_text()
    assert "| tuned (trial" in report and "Welch's t-test" in report
    assert "Tuned = the preset" not in report


def test_cpu_seconds_are_recorded_summed_and_reported(tmp_path) -> None:
    result = _tiny(tmp_path, tmp_path / "log", tune_fakes.by_depth)
    records = [json.loads(p.read_text()) for p in (result.out / "results").rglob("*.json")]
    assert records and all(r["cpu_seconds"] >= 0 for r in records)
    summary = json.loads(result.summary.read_text())
    tuning = [r for r in records if r["seed"] >= 1000]
    assert summary["study_tasks"] == len(tuning) and summary["evaluation_tasks"] == 4
    assert summary["study_cpu_seconds"] == pytest.approx(sum(r["cpu_seconds"] for r in tuning))
    assert summary["evaluation_cpu_seconds"] is not None
    assert "invocation_seconds" in summary and "evaluation_seconds" not in summary
    assert "| cost | wall time | CPU time | tasks |" in result.report.read_text()


def test_a_rerun_of_a_finished_study_computes_nothing_and_rewrites_its_outputs(tmp_path) -> None:
    log = tmp_path / "log"
    first = _tiny(tmp_path, log, tune_fakes.by_depth)
    runs = _runs(log)
    # What an older geql left: a summary with the old name, a result without its CPU time.
    summary = json.loads(first.summary.read_text())
    counts = summary["counts"]
    summary["evaluation_seconds"] = summary.pop("invocation_seconds")
    first.summary.write_text(json.dumps(summary))
    first.report.unlink()
    old = next((first.out / "results").rglob("seed-1000.json"))
    record = json.loads(old.read_text())
    del record["cpu_seconds"]
    old.write_text(json.dumps(record))

    again = _tiny(tmp_path, log, tune_fakes.by_depth)
    assert again.tasks_computed == 0 and _runs(log) == runs  # nothing trained again
    assert again.best_trial == first.best_trial and again.evaluation == first.evaluation
    summary = json.loads(again.summary.read_text())
    assert "invocation_seconds" in summary and "evaluation_seconds" not in summary
    assert summary["counts"] == counts and sum(counts.values()) == 3
    assert summary["study_cpu_seconds"] is None  # one task's CPU time is unknown
    (study_row,) = [line for line in again.report.read_text().splitlines() if "| study (" in line]
    assert "| n/a |" in study_row


def test_an_old_summary_still_renders(tmp_path) -> None:
    result = _tiny(tmp_path, tmp_path / "log", tune_fakes.by_depth)
    summary = json.loads(result.summary.read_text())
    summary["evaluation_seconds"] = summary.pop("invocation_seconds")
    for name in ("study_cpu_seconds", "evaluation_cpu_seconds", "study_tasks", "tuned_is_preset"):
        summary.pop(name, None)
        summary["evaluation"].pop(name, None)
    text = render(summary, {"report": result.report})
    assert "n/a" in text and f"{summary['evaluation_seconds']:,.1f} s" in text


def test_progress_takes_the_pair_other_commands_take() -> None:
    parse = build_parser().parse_args
    assert parse(["tune", "CartPole-v1"]).progress is None  # tqdm: shown on a terminal
    assert parse(["tune", "CartPole-v1", "--progress"]).progress is True
    assert parse(["tune", "CartPole-v1", "--no-progress"]).progress is False


def test_dry_run_checks_prints_and_writes_nothing(tmp_path, capsys) -> None:
    out = tmp_path / "run"
    argv = ["tune", "CartPole-v1", "--trials", "7", "--seeds", "2", "--eval-seeds", "3"]
    assert main([*argv, "--out", str(out), "--dry-run"]) == 0
    printed = capsys.readouterr().out
    assert "searched (" in printed and "max_depth [1, 6]" in printed and "fixed (" in printed
    assert "tuning seeds 1000, 1001; held-out seeds 0-2 (3)" in printed
    assert "at most 20 (7 trials x 2 tuning seeds = 14" in printed  # + 2 x 3 held-out
    assert "a new folder" in printed and "dry run: nothing run" in printed
    assert not out.exists()
    space = tmp_path / "space.toml"
    space.write_text("[approximator]\nmax_depth = {low = 0, high = 3}\n")  # 0: not a depth
    assert main([*argv, "--out", str(out), "--space", str(space), "--dry-run"]) == 2
    assert capsys.readouterr().err.count("\n") == 1 and not out.exists()


def test_dry_run_on_a_tuned_folder_says_it_resumes_or_refuses_other_settings(
    tmp_path, capsys
) -> None:
    result = _tiny(tmp_path, tmp_path / "log", tune_fakes.by_depth)
    before = sorted(p.stat().st_mtime_ns for p in result.out.rglob("*"))
    argv = ["tune", "CartPole-v1", "--trials", "3", "--seeds", "2", "--budget", "10",
            "--eval-seeds", "2", "--out", str(result.out), "--dry-run"]  # fmt: skip
    space = tmp_path / "depths.toml"
    space.write_text("[approximator]\nmax_depth = {choices = [2, 3]}\n")
    assert main([*argv, "--space", str(space)]) == 0
    assert "a run resumes it" in capsys.readouterr().out
    assert main([*argv, "--space", str(space), "--metric", "auc"]) == 2
    assert "metric was 'greedy', now 'auc'" in capsys.readouterr().err
    assert sorted(p.stat().st_mtime_ns for p in result.out.rglob("*")) == before
