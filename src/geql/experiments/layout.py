"""The names a results folder is read and written by: trial columns and shared artefacts.

A leaf (NumPy only): the worker side (:mod:`geql.experiments.trials`), the store, the shared
artefacts (:mod:`geql.experiments.shared`) and the report all agree on these names, so each
imports them from here rather than from one another.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

# The per-episode columns every trial has; agents may add any others (e.g. "final_elevation").
CORE_COLUMNS = {"return": np.float64, "length": np.int64, "wall_time": np.float64}

# The greedy policy's mean return over ``greedy_episodes`` fresh episodes after the run, kept in
# the last row of this column (NaN elsewhere), so the store's per-episode layout is unchanged.
GREEDY_COLUMN = "greedy_return"

# CPU seconds per episode (``EpisodeRecord.cpu_time``), an extra column: results written before
# it was recorded lack it, and their reports say n/a.
CPU_TIME_COLUMN = "cpu_time"

# The size in bytes of the trial's saved model (``agent.save``), in the last row of this column.
MODEL_BYTES_COLUMN = "model_bytes"

# The run's shared visual system (codebook and state collapser), under ``<run>/shared/``.
VISUAL_SYSTEM = "visual-system.npz"

# The spec-wide options that shape the shared visual system, and its fit's keyword for each.
FIT_OPTIONS = {
    "vision_frames": "n_frames",
    "vision_every": "every",
    "vision_clusters": "n_keypoint_clusters",
    "vision_detector": "detector",
    "vision_max_keypoints": "max_keypoints",
    "n_clusters": "n_clusters",
}


def shared_path(run_dir: str | Path, name: str) -> Path:
    """Where the shared artefact ``name`` of a run lives."""
    return Path(run_dir) / "shared" / name
