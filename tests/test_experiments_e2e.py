"""End to end through the real CLI with real agents, at small scale."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import fixture_envs  # noqa: F401  (registers Broken-v0 and Counting-v0, in code as specs need)
import numpy as np
import pytest
from processes import alive, descendants

from geql.cli import main
from geql.experiments.runner import make_plan
from geql.experiments.specs import available_specs, load_spec
from geql.experiments.store import ResultStore

NCHAIN = ["run", "nchain", "--scale", "quick", "--workers", "2", "--no-progress"]


def returns_in(run_dir: Path, spec_name: str, trials: int, episodes: int) -> dict:
    spec = load_spec(spec_name)
    store = ResultStore(run_dir)
    spec_hash = spec.spec_hash(episodes)
    return {
        (c.name, t): store.read_trial(c.name, t, episodes, spec_hash)["return"]
        for c in spec.configs
        for t in range(trials)
    }


def assert_same_returns(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        assert a[key].tobytes() == b[key].tobytes(), key


def test_run_report_rerun_refusal_and_force(tmp_path, capsys):
    out = tmp_path / "results"
    args = [*NCHAIN, "--trials", "4", "--episodes", "6", "--out", str(out)]
    assert main(args) == 0
    run_dir = out / "nchain-quick"
    assert sorted(p.name for p in (run_dir / "rmax").iterdir()) == [
        f"trial-{i}.parquet" for i in range(4)
    ]
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert manifest["spec"]["name"] == "nchain" and manifest["trials"] == 4
    assert manifest["configs"][1]["spawn_keys"] == [[1, t] for t in range(4)]
    first = returns_in(run_dir, "nchain", 4, 6)

    capsys.readouterr()
    assert main(args) == 0
    assert "0 trial(s) run, 20 already done" in capsys.readouterr().out

    assert main(["report", str(run_dir)]) == 0
    report = (run_dir / "report.md").read_text()
    assert "RMax significantly outperforms" in report and "running-average.png" in report
    # The compute table has every config's CPU seconds per trial (the agents record them).
    compute = report.split("## Compute")[1].split("\n## ")[0]
    row = next(line for line in compute.splitlines() if line.startswith("| rmax |"))
    cpu = row.strip("|").split("|")[3].strip()
    assert float(cpu.split(" +- ")[0]) >= 0, row
    assert (run_dir / "running-average.png").read_bytes()[:4] == b"\x89PNG"

    changed = [*NCHAIN, "--trials", "4", "--episodes", "7", "--out", str(out)]
    assert main(changed) == 2
    err = capsys.readouterr().err
    assert err.startswith("geql: error:") and "--force" in err and err.count("\n") == 1
    assert main([*changed, "--force"]) == 0
    backups = list(out.glob("nchain-quick.backup-*"))
    assert len(backups) == 1
    assert_same_returns(returns_in(backups[0], "nchain", 4, 6), first)
    assert main(["run", "no-such-spec", "--out", str(out)]) == 2


def test_corrupt_truncated_and_temp_files_are_recomputed(tmp_path, capsys):
    out = tmp_path / "results"
    args = [*NCHAIN, "--trials", "3", "--episodes", "5", "--out", str(out)]
    assert main(args) == 0
    run_dir = out / "nchain-quick"
    before = returns_in(run_dir, "nchain", 3, 5)
    truncated = run_dir / "rmax" / "trial-1.parquet"
    truncated.write_bytes(truncated.read_bytes()[:100])
    garbage = run_dir / "tabular-iauu" / "trial-2.parquet"
    garbage.write_bytes(b"\0" * 64)
    (run_dir / "tabular-iauu" / ".trial-0.parquet.999.tmp").write_bytes(b"half a file")
    capsys.readouterr()
    assert main(args) == 0
    assert "2 trial(s) run, 13 already done, 2 corrupt" in capsys.readouterr().out
    assert (run_dir / "rmax" / "trial-1.parquet.corrupt").exists()
    assert (run_dir / "tabular-iauu" / "trial-2.parquet.corrupt").exists()
    assert not list(run_dir.glob("*/.*.tmp"))
    assert_same_returns(returns_in(run_dir, "nchain", 3, 5), before)


def test_failing_trials_are_retried_reported_and_exit_nonzero(tmp_path, capsys):
    spec = Path(__file__).parent / "../src/geql/experiments/specs/nchain.toml"
    broken = tmp_path / "broken.toml"
    # An env that raises at run time makes every trial fail inside the worker, like a real bug.
    broken.write_text(spec.read_text().replace('env_id = "geql/NChain-v0"', 'env_id = "Broken-v0"'))
    out = tmp_path / "results"
    code = main(
        [
            "run",
            str(broken),
            "--scale",
            "quick",
            "--trials",
            "1",
            "--episodes",
            "2",
            "--retries",
            "1",
            "--workers",
            "2",
            "--no-progress",
            "--out",
            str(out),
        ]
    )
    assert code == 1
    err = capsys.readouterr().err
    assert err.count("FAILED") == 5 and "after 2 attempt(s)" in err and "env broke" in err
    failures = json.loads((out / "nchain-quick" / "failures.json").read_text())
    assert {f["config"] for f in failures} == {c.name for c in load_spec(broken).configs}
    assert main(["report", str(out / "nchain-quick")]) == 0
    assert "FAILED rmax trial 0" in (out / "nchain-quick" / "report.md").read_text()


@pytest.mark.slow
def test_blackjack_reproduce_writes_reports_and_index(tmp_path, monkeypatch):
    """The quick reproduction of the paper's four figures (the MinAtar spec's quick scale, which
    reproduce also plays where MinAtar is installed, is tested on its own: its games' episodes
    are thousands of steps, which this test's --episodes would make long)."""
    shipped = available_specs()
    paper = ["blackjack", "hill-climbing", "nchain", "visual-grid"]
    assert set(paper) <= set(shipped)
    monkeypatch.setattr("geql.cli.experiments.available_specs", lambda: paper)
    out = tmp_path / "results"
    code = main(
        [
            "reproduce",
            "--scale",
            "quick",
            "--trials",
            "2",
            "--episodes",
            "6",  # one retrain of the batch approximators (every 5 episodes)
            "--workers",
            "2",
            "--no-progress",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    index = (out / "README.md").read_text()
    for title in ("Blackjack", "n-Chain", "Visual Grid World", "Visual Hill Climbing"):
        assert title in index
    for name in ("blackjack-quick", "nchain-quick", "visual-grid-quick", "hill-climbing-quick"):
        assert (out / name / "report.md").exists() and (out / name / "running-average.png").exists()
    assert (out / "hill-climbing-quick" / "elevation-profile.png").exists()
    returns = returns_in(out / "blackjack-quick", "blackjack", 2, 6)
    assert len(returns) == 20 and all(
        np.all(np.isin(r, [-1.0, 0.0, 1.0, 1.5])) for r in returns.values()
    )


def test_reproduce_writes_the_reports_and_the_index_of_the_specs_it_finds(tmp_path, monkeypatch):
    """The fast lane's reproduce: the same command on n-Chain alone (the visual specs' shared
    systems and Blackjack's ten-config report are what make the whole reproduction slow)."""
    monkeypatch.setattr("geql.cli.experiments.available_specs", lambda: ["nchain"])
    out = tmp_path / "results"
    args = ["reproduce", "--scale", "quick", "--trials", "2", "--episodes", "12"]
    assert main([*args, "--workers", "2", "--no-progress", "--out", str(out)]) == 0
    index = (out / "README.md").read_text()
    assert "n-Chain" in index and "Blackjack" not in index
    assert (out / "nchain-quick" / "report.md").exists()
    assert (out / "nchain-quick" / "running-average.png").exists()
    assert not [p for p in out.iterdir() if p.name.startswith(("blackjack", "visual", "hill"))]
    assert len(returns_in(out / "nchain-quick", "nchain", 2, 12)) == 10


@pytest.mark.slow
def test_kill_minus_nine_then_resume_equals_an_uninterrupted_run(tmp_path):
    trials, episodes = 150, 30
    args = [*NCHAIN, "--trials", str(trials), "--episodes", str(episodes)]
    killed_out = tmp_path / "killed"
    run_dir = killed_out / "nchain-quick"
    # Own session, so kill -9 reaches the run's workers and fork server too (its process group).
    proc = subprocess.Popen(
        [sys.executable, "-m", "geql", *args, "--out", str(killed_out)],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        deadline = time.monotonic() + 60
        # Kill while the parent writes the first big chunk's files: some done, many not.
        while time.monotonic() < deadline and len(list(run_dir.glob("*/trial-*"))) < 50:
            assert proc.poll() is None, proc.stderr.read().decode()
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        proc.stderr.close()
    done = len(list(run_dir.glob("*/trial-*.parquet")))
    assert 0 < done < 3 * trials, "the kill must land mid-run"

    assert main([*args, "--out", str(killed_out)]) == 0
    clean_out = tmp_path / "clean"
    assert main([*args, "--out", str(clean_out)]) == 0
    assert_same_returns(
        returns_in(run_dir, "nchain", trials, episodes),
        returns_in(clean_out / "nchain-quick", "nchain", trials, episodes),
    )


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads the process tree from /proc")
@pytest.mark.parametrize(
    "sig", [signal.SIGTERM, pytest.param(signal.SIGKILL, marks=pytest.mark.slow)]
)
def test_killing_a_run_leaves_no_worker_processes_behind(tmp_path, sig):
    # Only the run's own process gets the signal (not its process group), as from `kill PID`.
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "geql",
            "run",
            "blackjack",
            "--scale",
            "quick",
            "--workers",
            "2",
            "--no-progress",
            "--out",
            str(tmp_path),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not list(tmp_path.glob("*/*/trial-*.parquet")):
            assert proc.poll() is None
            time.sleep(0.05)
        workers = descendants(proc.pid)
        assert len(workers) >= 3  # the fork server and its two workers, at least
        proc.send_signal(sig)
        proc.wait(timeout=30)
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline and any(alive(p) for p in workers):
            time.sleep(0.1)
        assert not [p for p in workers if alive(p)], "worker processes outlived the run"
    finally:
        for pid in descendants(proc.pid) | {proc.pid}:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)


@pytest.mark.slow
def test_ray_backend_gives_the_local_results(tmp_path):
    pytest.importorskip("ray")
    args = [
        "run",
        "nchain",
        "--scale",
        "quick",
        "--trials",
        "3",
        "--episodes",
        "8",
        "--workers",
        "2",
        "--no-progress",
    ]
    assert main([*args, "--backend", "ray", "--out", str(tmp_path / "ray")]) == 0
    assert main([*args, "--out", str(tmp_path / "local")]) == 0
    plan = make_plan(load_spec("nchain"), "quick", 3, 8)
    assert_same_returns(
        returns_in(tmp_path / "ray" / plan.folder_name, "nchain", 3, 8),
        returns_in(tmp_path / "local" / plan.folder_name, "nchain", 3, 8),
    )


def test_declared_per_step_values_are_stored_and_read_back(tmp_path):
    spec = Path(__file__).parent / "../src/geql/experiments/specs/nchain.toml"
    counting = tmp_path / "counting.toml"
    text = spec.read_text().replace('env_id = "geql/NChain-v0"', 'env_id = "Counting-v0"')
    text = text.replace("[env_kwargs]\nmax_episode_steps = 50\n", "")
    profile = (
        '[profile]\nkey = "state"\nconfigs = ["rmax", "tabular-iauu"]\nblocks = 3\n'
        'colors = { rmax = "black" }\n\n'
    )
    counting.write_text(text.replace("[scales.paper]", profile + "[scales.paper]"))
    out = tmp_path / "results"
    args = ["run", str(counting), "--scale", "quick", "--trials", "2", "--episodes", "3"]
    assert main([*args, "--workers", "1", "--no-progress", "--out", str(out)]) == 0
    run_dir = out / "nchain-quick"
    store = ResultStore(run_dir)
    spec_hash = json.loads((run_dir / "manifest.json").read_text())["spec_hash"]
    columns = store.read_trial("tabular-iauu", 1, 3, spec_hash)
    states = columns["step_state"]
    assert len(states) == 3 and all(
        len(s) == length + 1 for s, length in zip(states, columns["length"], strict=True)
    )
    assert all(s[0] == 0 and set(np.unique(s)) <= set(range(5)) for s in states)
    # Trial 1 of tabular-iauu, re-run in this process, records the same states.
    job = next(
        j
        for j in make_plan(load_spec(counting), "quick", 2, 3).jobs()
        if j.config == "tabular-iauu" and j.trial == 1
    )
    from geql.experiments.trials import run_trial

    again = run_trial(job)["step_state"]
    assert all(np.array_equal(a, b) for a, b in zip(again, states, strict=True))
    assert main(["report", str(run_dir)]) == 0
    # The spec's profile figure: the state relative to the start, per step, per third of the run.
    figure = run_dir / "state-profile.png"
    assert figure.stat().st_size > 1000
    assert "![state profile](state-profile.png)" in (run_dir / "report.md").read_text()


def test_a_resume_under_another_install_is_noted_and_reported(tmp_path, capsys):
    out = tmp_path / "results"
    args = [*NCHAIN, "--trials", "2", "--episodes", "5", "--out", str(out)]
    assert main(args) == 0
    run_dir = out / "nchain-quick"
    assert "note:" not in capsys.readouterr().err
    # Stand in for trials written by an older numpy: rewrite one finished trial's record.
    store, h = ResultStore(run_dir), load_spec("nchain").spec_hash(5)
    columns, identity = store.read_trial_record("rmax", 0, 5, h)
    identity["environment"]["numpy"] = "0.0.test"
    meta = {k: v for k, v in identity.items() if k not in ("config", "trial", "columns")}
    store.write_trial("rmax", 0, columns, meta)
    assert main([*NCHAIN, "--trials", "3", "--episodes", "5", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "5 trial(s) run, 10 already done" in captured.out
    assert "computed under 2 software environments" in captured.err
    assert main(["report", str(run_dir)]) == 0
    header = (run_dir / "report.md").read_text().split("## Figure")[0]
    assert "**2 environments**" in header and "numpy 0.0.test" in header and "(1 trials)" in header
