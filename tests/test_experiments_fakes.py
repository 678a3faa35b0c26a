"""Stand-in trial functions for the runner tests (no tests here).

They live in their own light module because worker processes import it to unpickle them: the
heavier test module (pytest, SciPy) would cost every fresh worker seconds.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from geql.experiments.trials import TrialJob

MEANS = {"tabular-iauu": 1.0, "tabular-uniform": 0.0, "rmax": 3.0}


def fake_trial(job: TrialJob) -> dict[str, np.ndarray]:
    """A stand-in agent: returns drawn from the trial's own seed, an extra column per episode."""
    rng = np.random.default_rng(job.seed_sequence())
    returns = rng.normal(MEANS[job.config], 1.0, job.episodes)
    return {
        "return": returns,
        "length": np.full(job.episodes, 3),
        "wall_time": np.zeros(job.episodes),
        "final_elevation": returns.cumsum(),
    }


def flaky_trial(marker_dir: str, mode: str, job: TrialJob) -> dict[str, np.ndarray]:
    """Fails (raise or kill its worker) on trial 1 of tabular-iauu: once, or always."""
    if job.config == "tabular-iauu" and job.trial == 1:
        marker = Path(marker_dir) / f"attempt-{job.config}-{job.trial}"
        first = not marker.exists()
        marker.write_text("x")
        if mode == "always":
            raise RuntimeError("this trial always fails")
        if first and mode == "raise":
            raise RuntimeError("transient failure")
        if first and mode == "crash":
            os._exit(3)
    return fake_trial(job)


GAME_MEANS = {"short": 1.0, "long": 4.0}


def fake_step_trial(job: TrialJob) -> dict[str, np.ndarray]:
    """A stand-in agent on a budget of env steps: episodes of random length until the budget.

    Like geql's agents, it ends on the episode that reaches the budget, so trials differ in
    their number of episodes; returns grow with the config ("rmax" learns more) and the game.
    """
    assert job.episodes is None and job.steps is not None
    rng = np.random.default_rng(job.seed_sequence())
    game = job.config.split(".")[0]
    lengths: list[int] = []
    while sum(lengths) < job.steps:
        lengths.append(int(rng.integers(1, 8)))
    n = len(lengths)
    scale = 2.0 if job.config.endswith("rmax") else 1.0
    returns = GAME_MEANS.get(game, 1.0) * scale * np.linspace(0.2, 1.0, n) + rng.normal(0, 0.1, n)
    return {
        "return": returns,
        "length": np.asarray(lengths),
        "wall_time": np.full(n, 0.001),
        "cpu_time": np.full(n, 0.0008),
    }
