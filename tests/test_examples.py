"""Every script in examples/ runs as a user runs it (``python examples/NAME.py``), at its small
scale, and produces what it says: its printed results and its files."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import geql

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def run_example(name: str, *args: str, cwd: Path) -> str:
    """Run ``examples/<name>.py --small ARGS`` in ``cwd``; its stdout (exit 0 asserted)."""
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT / "src"), env.get("PYTHONPATH")]))
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / f"{name}.py"), "--small", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


def number(pattern: str, text: str) -> float:
    """The number the regex ``pattern`` captures in ``text`` (which must match)."""
    found = re.search(pattern, text)
    assert found, f"{pattern!r} not in:\n{text}"
    return float(found.group(1))


def test_every_example_is_tested_and_listed_in_the_readme() -> None:
    scripts = {path.stem for path in EXAMPLES.glob("*.py")}
    tested = set(re.findall(r'run_example\(\s*"(\w+)"', Path(__file__).read_text()))
    assert scripts == tested
    listed = (EXAMPLES / "README.md").read_text()
    assert all(f"{name}.py" in listed for name in scripts)


def test_blackjack_quickstart(tmp_path) -> None:
    out = run_example("blackjack_quickstart", "--out", "out", cwd=tmp_path)
    greedy = number(r"greedy policy over 200 hands: ([-+.\d]+)", out)
    random = number(r"random policy over 200 hands: ([-+.\d]+)", out)
    assert greedy > random  # 300 hands already beat random play
    assert "the loaded agent" in out
    assert geql.load(tmp_path / "out" / "blackjack.npz").env.spec.id == "geql/Blackjack-v0"


def test_cartpole_eval_callback(tmp_path) -> None:
    out = run_example("cartpole_eval_callback", "--out", "out", cwd=tmp_path)
    evaluations = re.findall(r"eval at (\d+) steps", out)
    assert len(evaluations) == 3  # every 1,000 of 3,000 steps
    best = number(r"best evaluation: ([.\d]+)", out)
    assert number(r"loaded back: ([.\d]+)", out) == best  # the file holds the best policy
    assert (tmp_path / "out" / "best.npz").is_file()
    logs = tmp_path / "out" / "tensorboard"
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        assert "tensorboard is not installed" in out and not logs.exists()
    else:
        assert list(logs.glob("cartpole_1/events.out.tfevents.*"))


def test_custom_env(tmp_path) -> None:
    out = run_example("custom_env", cwd=tmp_path)
    greedy = number(r"GEQL's greedy policy: ([-+.\d]+)", out)
    random = number(r"uniformly random: ([-+.\d]+)", out)
    assert greedy > random + 1.0  # it learned to walk to the door, not into the pit


@pytest.mark.slow
def test_visual_grid(tmp_path) -> None:
    out = run_example("visual_grid", "--out", "out", cwd=tmp_path)
    assert "127 features per frame" in out
    assert np.isfinite(number(r"greedy return over 3 episodes: ([-.\d]+)", out))
    agent = geql.load(tmp_path / "out" / "visual-grid.npz")
    assert agent.featurizer.n_features == 127


@pytest.mark.slow
def test_reproduce_figure(tmp_path) -> None:
    out = run_example("reproduce_figure", "--out", str(tmp_path), cwd=tmp_path)
    assert "30 trial(s) run" in out  # 5 configurations x 6 trials
    report = tmp_path / "nchain-quick" / "report.md"
    assert report.is_file() and "RMax" in report.read_text()
    assert "[holds] RMax significantly outperforms" in out
