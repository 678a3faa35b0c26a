"""Artefacts fit once per run and shared by every trial: the paper's visual system.

For a spec with ``featurizer = "visual"`` the codebook and the state collapser are fit once
(:func:`geql.visual_system.fit_visual_system`, seeded from the spec's root seed), written to
``<run>/shared/visual-system.npz`` and recorded by SHA-256 in the manifest. Every trial, and
every resume, loads that file and checks its hash, so all algorithms and trials see the same
features and the same ``phi``, as in the paper.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

import geql.envs  # noqa: F401  (registers the geql/ ids)
from geql import visual_system  # looked up at each call, so a test can count the fits
from geql.errors import ConfigError, CorruptFileError
from geql.experiments.layout import FIT_OPTIONS, VISUAL_SYSTEM, shared_path
from geql.experiments.specs import ExperimentSpec
from geql.experiments.store import ResultStore

__all__ = ["VISUAL_SYSTEM", "prepare_shared", "shared_path", "visual_system_options"]

# The visual system's seed: the spec's root seed with a key no trial uses (trials use pairs).
VISUAL_SYSTEM_SEED_KEY = 1 << 20

# The detector of a spec that names no ``vision_detector``: SIFT, what such specs' results
# (Visual Grid World's) were run with. ``featurizer="visual"`` outside a spec defaults to ORB
# (geql.vision.features.DEFAULT_DETECTOR); a spec's hash leaves out a detector it does not name,
# so this stays SIFT for as long as the results format does.
SPEC_DETECTOR = "sift"


def visual_system_options(spec: ExperimentSpec) -> dict[str, Any]:
    """The fit's options from the spec's shared ``agent_kwargs`` (validated when it loaded).

    The detector is ``SPEC_DETECTOR`` unless the spec names one.
    """
    for config in spec.configs:
        own = sorted(set(config.agent_kwargs) & set(FIT_OPTIONS))
        if own:
            raise ConfigError(
                f"spec {spec.name!r}, config {config.name!r}: {own} shape the shared visual "
                "system; set them in the spec-wide [agent_kwargs]"
            )
    options = {FIT_OPTIONS[k]: v for k, v in spec.agent_kwargs.items() if k in FIT_OPTIONS}
    return {"detector": SPEC_DETECTOR} | options


def prepare_shared(spec: ExperimentSpec, store: ResultStore) -> dict[str, str]:
    """Fit or verify the run's shared artefacts; ``file name -> SHA-256`` (empty if none)."""
    if spec.featurizer != "visual":
        return {}
    manifest = store.read_manifest() or {}
    recorded = manifest.get("shared", {}).get(VISUAL_SYSTEM)
    path = shared_path(store.run_dir, VISUAL_SYSTEM)
    if recorded is not None and path.is_file():
        visual_system.VisualSystem.load(path, recorded)  # refuses a changed or corrupt file
        return {VISUAL_SYSTEM: recorded}
    env = gym.make(spec.env_id, **spec.env_kwargs)
    try:
        seed = np.random.SeedSequence(spec.seed, spawn_key=(VISUAL_SYSTEM_SEED_KEY,))
        system = visual_system.fit_visual_system(env, seed, **visual_system_options(spec))
    finally:
        env.close()
    path.parent.mkdir(parents=True, exist_ok=True)
    digest = system.save(path)
    if recorded is not None and digest != recorded:
        raise CorruptFileError(
            f"{path} was missing and its refit differs from the one this run recorded; "
            "pass --force to start the run afresh"
        )
    manifest["shared"] = {VISUAL_SYSTEM: digest}
    store.write_manifest(manifest)
    return {VISUAL_SYSTEM: digest}
