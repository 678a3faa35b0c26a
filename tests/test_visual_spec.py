"""A visual figure fits the experiment spec format: a spec file run through the real CLI."""

from __future__ import annotations

import pandas as pd

from geql.cli import main

SPEC = """
name = "visual-grid-tiny"
title = "Visual Grid World (tiny)"
env_id = "geql/VisualGridWorld-v0"
featurizer = "visual"
seed = 5
last_k = 1

[env_kwargs]
width = 96
height = 72

[agent_kwargs]
vision_frames = 24
vision_every = 4
collapser_samples = 100

[scales.quick]
trials = 2
episodes = 3

[scales.paper]
trials = 2
episodes = 3

[[configs]]
name = "booster-iauu"
approximator = "booster"
exploration = "iauu"

[[configs]]
name = "linear-uniform"
approximator = "linear"
exploration = "uniform"

[[claims]]
id = "booster-beats-linear"
text = "booster beats linear"
kind = "greater"
pairs = [["booster-iauu", "linear-uniform"]]
"""


def test_a_visual_spec_runs_and_reports_without_runner_changes(tmp_path) -> None:
    spec = tmp_path / "visual-grid-tiny.toml"
    spec.write_text(SPEC)
    out = tmp_path / "results"
    args = ["run", str(spec), "--scale", "quick", "--workers", "1", "--no-progress"]
    assert main([*args, "--out", str(out)]) == 0
    run_dir = out / "visual-grid-tiny-quick"
    trial = pd.read_parquet(run_dir / "booster-iauu" / "trial-0.parquet")
    assert len(trial) == 3 and {"return", "length", "final_elevation"} <= set(trial.columns)
    assert (trial["length"] >= 1).all()
    assert main(["report", str(run_dir)]) == 0
    assert (run_dir / "report.md").exists() and (run_dir / "running-average.png").exists()
