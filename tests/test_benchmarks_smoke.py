"""The comparison and ablation scripts run end to end at a tiny scale (their tables are in the
README; the full runs take minutes to hours)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).parent.parent / "benchmarks"


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, *args], capture_output=True, text=True, timeout=600, cwd=BENCHMARKS
    )


def test_compare_geql_methods_print_a_table() -> None:
    done = _run(
        "compare_sb3.py", "--seeds", "2", "--tasks", "blackjack,nchain",
        "--methods", "geql default preset,geql paper preset",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    rows = [line for line in done.stdout.splitlines() if line.startswith("| Blackjack |")]
    assert len(rows) == 2 and "geql paper preset | -0.1829" in rows[1]


def test_compare_refuses_unknown_names_before_running() -> None:
    done = _run("compare_sb3.py", "--tasks", "pong")
    assert done.returncode == 2 and "unknown tasks ['pong']" in done.stderr
    done = _run("compare_sb3.py", "--seeds", "0")
    assert done.returncode == 2 and "must be >= 1, got 0" in done.stderr


def test_compare_with_stable_baselines3() -> None:
    pytest.importorskip("stable_baselines3", reason="the [compare] extra is not installed")
    done = _run("compare_sb3.py", "--seeds", "1", "--tasks", "nchain", "--methods", "sb3 dqn")
    assert done.returncode == 0 and "| n-Chain | sb3 dqn |" in done.stdout, done.stderr


def test_ablation_runs_one_variant() -> None:
    done = _run(
        "ablation_defaults.py", "--seeds", "2", "--blackjack-seeds", "2", "--variants", "paper"
    )
    assert done.returncode == 0, done.stderr
    assert "| paper |" in done.stdout


def test_visual_grid_ablation_runs_one_variant() -> None:
    done = _run("ablation_visual_grid.py", "--seeds", "1", "--episodes", "2", "--variants", "geql")
    assert done.returncode == 0, done.stderr
    assert "| geql |" in done.stdout
    done = _run("ablation_visual_grid.py", "--variants", "nope")
    assert done.returncode == 2 and "unknown variants ['nope']" in done.stderr
