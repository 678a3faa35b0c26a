"""geql tune end to end: a tiny study through the CLI, resuming after kill -9, retries, pruning."""

from __future__ import annotations

import functools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import geql
from geql.cli import main
from geql.tuning import tune
from geql.tuning.folder import check_settings

optuna = pytest.importorskip("optuna")
sys.path.insert(0, str(Path(__file__).parent))
import tune_fakes  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DEPTHS = {"approximator": {"max_depth": {"choices": [1, 2, 3, 4, 5, 6]}}}


def _only_depth(tmp_path: Path) -> Path:
    """A space with every other parameter fixed: trials differ by max_depth only."""
    fixed = "\n".join(
        f"{name} = {value!r}".replace("True", "true").replace("False", "false")
        for name, value in {
            "action_encoding": "shared",
            "double_q": False,
        }.items()
    )
    path = tmp_path / "space.toml"
    path.write_text(
        "[agent]\ngamma = 0.99\n[approximator]\nmax_depth = {choices = [1, 2, 3, 4, 5, 6]}\n"
        + fixed
        + "\nalpha0 = 0.2\nmin_transitions = 30000\nsteps_per_tree = 35\ntarget_every = 20\n"
        "l2_regularization = 10.0\nadvantage_learning = 0.0\n"
        "[exploration]\nepsilon0 = 0.4\nepsilon_decay = 0.04\nepsilon_min = 0.01\n"
    )
    return path


def _log_lines(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines()]


def _study(out: Path, name: str):
    from optuna.storages.journal import JournalFileBackend

    storage = optuna.storages.JournalStorage(JournalFileBackend(str(out / "study.journal")))
    return optuna.load_study(study_name=name, storage=storage)


def _check_outputs(out: Path, tmp_path: Path) -> None:
    summary = json.loads((out / "summary.json").read_text())
    report = (out / "report.md").read_text()
    assert (out / "history.png").stat().st_size > 1000
    assert "are disjoint" in report and "## Best trials" in report
    assert "## Hyperparameter importance" in report
    evaluation = summary["evaluation"]
    assert evaluation["seeds"] == [0, 1] and len(evaluation["tuned"]["values"]) == 2
    assert not set(evaluation["seeds"]) & set(summary["settings"]["tune_seeds"])
    params = geql.load_params(out / "best.toml")
    agent = geql.make_agent("CartPole-v1", **params)
    assert agent.config["max_depth"] == summary["best"]["params"]["max_depth"]
    code = main(["train", "CartPole-v1", "--config", str(out / "best.toml"), "--steps", "200"])
    assert code == 0


def _tiny_cli(tmp_path: Path, backend: str) -> Path:
    out = tmp_path / f"run-{backend}"
    argv = [
        "tune", "CartPole-v1", "--trials", "3", "--seeds", "2", "--budget", "300",
        "--eval-seeds", "2", "--eval-episodes", "2", "--workers", "2", "--backend", backend,
        "--out", str(out), "--no-progress",
    ]  # fmt: skip
    assert main(argv) == 0
    return out


@pytest.mark.slow
def test_a_tiny_study_through_the_cli_locally(tmp_path, capsys) -> None:
    out = _tiny_cli(tmp_path, "local")
    printed = capsys.readouterr().out
    # At this budget the best trial may be the preset itself (then one held-out line says so).
    assert "held-out tuned" in printed or "tuned = the preset" in printed
    assert "held-out " in printed and "best.toml" in printed
    _check_outputs(out, tmp_path)
    summary = json.loads((out / "summary.json").read_text())
    assert sum(summary["counts"].values()) == 3
    # The same command again: the study is done, nothing is computed again.
    before = sorted(p.stat().st_mtime_ns for p in (out / "results").rglob("*.json"))
    assert main(["tune", "CartPole-v1", "--trials", "3", "--seeds", "2", "--budget", "300",
                 "--eval-seeds", "2", "--eval-episodes", "2", "--workers", "2",
                 "--out", str(out), "--no-progress"]) == 0  # fmt: skip
    after = sorted(p.stat().st_mtime_ns for p in (out / "results").rglob("*.json"))
    assert before == after


@pytest.mark.slow
def test_a_tiny_study_on_ray(tmp_path) -> None:
    pytest.importorskip("ray")
    out = _tiny_cli(tmp_path, "ray")
    _check_outputs(out, tmp_path)


def test_a_rerun_with_other_settings_is_refused_naming_the_field(tmp_path, capsys) -> None:
    out = tmp_path / "run"
    base = ["tune", "CartPole-v1", "--trials", "2", "--seeds", "1", "--eval-seeds", "1"]
    settings = tune_settings_of(base + ["--budget", "10"], out)
    check_settings(out, settings)  # what a first run records
    code = main([*base, "--budget", "20", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "budget was 10, now 20" in err and err.count("\n") == 1
    assert not (out / "study.journal").exists()  # refused before the study was opened


def tune_settings_of(argv: list[str], out: Path) -> dict:
    """The settings a run of ``argv`` records, captured from the folder check."""
    captured = {}

    def capture(folder, settings):
        captured.update(settings)
        raise SystemExit(0)

    import geql.tuning.api as tuning_api

    original = tuning_api.check_settings
    tuning_api.check_settings = capture
    try:
        with pytest.raises(SystemExit):
            main([*argv, "--out", str(out)])
    finally:
        tuning_api.check_settings = original
    return captured


def test_a_failing_trial_is_retried_then_recorded(tmp_path) -> None:
    log = tmp_path / "log"
    space = {"approximator": {"max_depth": {"choices": [2, 3]}}}
    result = tune(
        "CartPole-v1", trials=4, seeds=2, budget=10, eval_seeds=1, space=space,
        out=tmp_path / "run", progress=False, workers=1,
        seed_fn=functools.partial(tune_fakes.fails_when_deep, str(log)),
    )  # fmt: skip
    summary = json.loads(result.summary.read_text())
    failed = [t for t in summary["trials"] if t["state"] == "FAIL"]
    assert failed and all("depth 3 always fails" in t["error"] for t in failed)
    fails = [line for line in _log_lines(log) if line["event"] == "fail"]
    assert len(fails) == 3 * len(failed)  # three attempts of the first seed, then FAIL
    assert result.best_params["max_depth"] == 2

    flaky_log = tmp_path / "flaky-log"
    result = tune(
        "CartPole-v1", trials=2, seeds=2, budget=10, eval_seeds=1, space=space,
        out=tmp_path / "flaky", progress=False, workers=1,
        seed_fn=functools.partial(tune_fakes.flaky, str(flaky_log)),
    )  # fmt: skip
    summary = json.loads(result.summary.read_text())
    assert summary["counts"]["COMPLETE"] == 2  # a failed attempt is retried, not recorded


def test_a_study_built_to_prune_prunes(tmp_path) -> None:
    result = tune(
        "CartPole-v1", trials=12, seeds=3, budget=10, eval_seeds=1, space=DEPTHS,
        out=tmp_path / "run", progress=False, workers=1,
        seed_fn=functools.partial(tune_fakes.by_depth, ""), pruner_startup=2,
    )  # fmt: skip
    summary = json.loads(result.summary.read_text())
    pruned = [t for t in summary["trials"] if t["state"] == "PRUNED"]
    assert pruned, summary["counts"]
    assert all(len(t["values"]) < 3 for t in pruned)  # stopped before their last seed
    assert result.best_params["max_depth"] == 6


SCRIPT = """
import functools
import sys
sys.path.insert(0, {tests!r})
import tune_fakes
from geql.tuning import tune
from geql.tuning.folder import check_settings

if __name__ == "__main__":
    tune("CartPole-v1", trials={trials}, seeds=3, budget=10, eval_seeds=2, space={space!r},
         out={out!r}, progress=False, workers=2,
         seed_fn=functools.partial(tune_fakes.slow_by_depth, {log!r}))
"""


@pytest.mark.slow
def test_kill_9_then_rerun_resumes_without_repeating_a_completed_trial(tmp_path) -> None:
    out, log = tmp_path / "run", tmp_path / "log"
    space = _only_depth(tmp_path)
    script = tmp_path / "study.py"
    script.write_text(
        SCRIPT.format(
            tests=str(ROOT / "tests"), trials=8, space=str(space), out=str(out), log=str(log)
        )
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    process = subprocess.Popen([sys.executable, str(script)], env=env, start_new_session=True)
    deadline = time.monotonic() + 60
    while len(_log_lines(log)) < 8 and time.monotonic() < deadline:  # some trials complete
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    process.wait()
    time.sleep(1.0)  # the workers notice their driver is gone
    study = _study(out, "CartPole-v1-booster-uniform")
    complete = {t.number: t.params for t in study.trials if t.state.name == "COMPLETE"}
    running = [t.number for t in study.trials if t.state.name == "RUNNING"]
    assert complete and running, "the kill should land mid-study"
    first_run = len(_log_lines(log))

    subprocess.run([sys.executable, str(script)], env=env, check=True, timeout=120)
    study = _study(out, "CartPole-v1-booster-uniform")
    after = {t.number: t.params for t in study.trials if t.state.name == "COMPLETE"}
    assert all(after[n] == params for n, params in complete.items())  # kept, unchanged
    interrupted = [t for t in study.trials if t.user_attrs.get("geql_interrupted")]
    assert sorted(t.number for t in interrupted) == sorted(running)
    counted = [t for t in study.trials if not t.user_attrs.get("geql_interrupted")]
    assert len([t for t in counted if t.state.name in ("COMPLETE", "PRUNED", "FAIL")]) == 8
    # No (parameters, seed) of a trial completed before the kill was computed again: its
    # parameters (max_depth alone varies) are never run in the second process.
    depths_done = {params["max_depth"] for params in complete.values()}
    second = _log_lines(log)[first_run:]
    tuning = [line for line in second if line["seed"] >= 1000]  # not the held-out evaluation
    repeated = [line for line in tuning if line["params"]["max_depth"] in depths_done]
    assert not repeated, repeated
    assert (out / "best.toml").exists() and (out / "report.md").exists()
