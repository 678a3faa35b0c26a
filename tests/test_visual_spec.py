"""A visual figure fits the experiment spec format: a spec file run through the real CLI."""

from __future__ import annotations

import numpy as np
import pandas as pd

from geql.cli import main

SPEC = """
name = "visual-grid-tiny"
title = "Visual Grid World (tiny)"
env_id = "geql/VisualGridWorld-v0"
featurizer = "visual"
seed = 5
last_k = 1
greedy_episodes = 1

[paper_greedy]
booster-iauu = -34.22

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
    # The greedy policy after the run: in the last row of its column, and in the report.
    greedy = trial["greedy_return"].to_numpy()
    assert np.isnan(greedy[:-1]).all() and -1000 < greedy[-1] <= 0
    report = (run_dir / "report.md").read_text()
    assert "## The greedy policy after the run" in report and "| -34.22 |" in report


def test_the_visual_system_is_fit_once_per_run_and_shared_by_every_trial(
    tmp_path, monkeypatch
) -> None:
    import json

    import numpy as np

    import geql.visual_system
    from geql.experiments.runner import make_plan
    from geql.experiments.shared import VISUAL_SYSTEM
    from geql.experiments.specs import load_spec
    from geql.experiments.trials import run_trial

    spec = tmp_path / "visual-grid-tiny.toml"
    spec.write_text(SPEC)
    fits = []
    real_fit = geql.visual_system.fit_visual_system
    monkeypatch.setattr(
        geql.visual_system, "fit_visual_system", lambda *a, **k: fits.append(1) or real_fit(*a, **k)
    )
    out = tmp_path / "results"
    args = ["run", str(spec), "--scale", "quick", "--workers", "1", "--no-progress"]
    assert main([*args, "--trials", "1", "--out", str(out)]) == 0
    run_dir = out / "visual-grid-tiny-quick"
    shared = run_dir / "shared" / VISUAL_SYSTEM
    recorded = json.loads((run_dir / "manifest.json").read_text())["shared"][VISUAL_SYSTEM]
    assert len(fits) == 1 and shared.is_file() and len(recorded) == 64
    first_bytes = shared.read_bytes()
    # Resuming with more trials loads the same system: no second fit, same file, same hash.
    assert main([*args, "--trials", "2", "--out", str(out)]) == 0
    assert len(fits) == 1 and shared.read_bytes() == first_bytes
    assert json.loads((run_dir / "manifest.json").read_text())["shared"][VISUAL_SYSTEM] == recorded
    # A trial builds its agent on the shared system: it fits no featurizer of its own, and it
    # gives the returns the run stored.
    import geql.vision.features

    def no_fit(*args, **kwargs):
        raise AssertionError("a trial fitted its own visual featurizer")

    monkeypatch.setattr(geql.vision.features, "fit_visual_featurizer", no_fit)
    job = next(
        j.with_shared(run_dir, {VISUAL_SYSTEM: recorded})
        for j in make_plan(load_spec(spec), "quick", 2, 3).jobs()
        if j.config == "booster-iauu" and j.trial == 1
    )
    again = run_trial(job)["return"]
    stored = pd.read_parquet(run_dir / "booster-iauu" / "trial-1.parquet")["return"].to_numpy()
    np.testing.assert_array_equal(again, stored)
    # A changed shared file is refused, not silently used.
    shared.write_bytes(first_bytes[:-10] + b"0123456789")
    assert main([*args, "--trials", "2", "--out", str(out)]) == 2


def test_the_visual_featurizer_defaults_to_orb_and_a_spec_naming_no_detector_keeps_sift() -> None:
    """``featurizer="visual"`` detects with ORB unless told otherwise, as the hill-climbing
    figures do. A spec's hash leaves out a detector it does not name, so a spec that names none
    (Visual Grid World's) must still fit its shared system with SIFT, what its results were run
    with; one that names a detector gets it."""
    import gymnasium as gym

    import geql
    from geql.experiments.shared import visual_system_options
    from geql.experiments.specs import load_spec

    small = {"vision_frames": 8, "vision_every": 4}
    env = gym.make("geql/VisualGridWorld-v0")  # ORB needs frames of this size (320 x 240)
    assert geql.make_agent(env, "linear", featurizer="visual", **small).featurizer.detector == "orb"
    env = gym.make("geql/VisualGridWorld-v0", width=96, height=72)
    sift = geql.make_agent(env, "linear", featurizer="visual", vision_detector="sift", **small)
    assert sift.featurizer.detector == "sift"
    for name, detector in (("visual-grid", "sift"), ("visual-grid-deep", "sift")):
        assert visual_system_options(load_spec(name))["detector"] == detector
    for name in ("hill-climbing", "hill-climbing-deep"):
        assert visual_system_options(load_spec(name))["detector"] == "orb"
