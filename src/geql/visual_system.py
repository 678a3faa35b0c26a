"""The paper's shared visual system: one keypoint codebook and one state collapser per task.

Section 5.1 of the paper trains both offline and once per task: the codebook by k-means on the
key points of every 20th frame of five minutes of random play (600 frames at two actions per
second), the state-collapsing function by k-means on the feature vectors of every 20th frame of
another five minutes. Every algorithm and every trial then uses the same two. A
:class:`VisualSystem` holds that pair; :func:`fit_visual_system` fits it, ``save`` / ``load``
keep it in one ``.npz`` whose SHA-256 the experiment manifest records, and
``make_agent(..., visual_system=...)`` builds an agent on it (its featurizer, and IAUU's
``phi``) instead of fitting its own.
"""

from __future__ import annotations

import hashlib
import io
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from geql.atomic import atomic_write_bytes
from geql.errors import CorruptFileError
from geql.exploration import StateCollapser
from geql.vision import VisualFeaturizer, exploration_frames, fit_visual_featurizer

FORMAT = "geql-visual-system-1"


@dataclass
class VisualSystem:
    """A fitted keypoint featurizer and the state collapser fit on its features."""

    featurizer: VisualFeaturizer
    collapser: StateCollapser

    def to_bytes(self) -> bytes:
        """The ``.npz`` bytes (no pickle) that :meth:`from_bytes` reads back."""
        arrays = (
            {"format": np.array(FORMAT)}
            | self.featurizer.to_arrays("featurizer_")
            | self.collapser.to_arrays("collapser_")
        )
        buffer = io.BytesIO()
        np.savez(buffer, **arrays)
        return buffer.getvalue()

    def save(self, path: str | os.PathLike[str]) -> str:
        """Write the system to ``path`` atomically; return the file's SHA-256 (hex)."""
        data = self.to_bytes()
        atomic_write_bytes(path, data)
        return hashlib.sha256(data).hexdigest()

    @classmethod
    def from_bytes(cls, data: bytes, where: str = "visual system") -> VisualSystem:
        """Rebuild a system from :meth:`to_bytes` output, or a CorruptFileError."""
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as npz:
                arrays = {key: npz[key] for key in npz.files}
            if str(arrays.get("format")) != FORMAT:
                raise CorruptFileError(f"{where} is not a geql visual system")
            featurizer = VisualFeaturizer.from_arrays(arrays, prefix="featurizer_")
            collapser = StateCollapser.from_arrays(arrays, prefix="collapser_")
        except (OSError, ValueError, KeyError) as error:
            raise CorruptFileError(f"{where} is corrupt ({error})") from error
        return cls(featurizer, collapser)

    @classmethod
    def load(cls, path: str | os.PathLike[str], expected_sha256: str | None = None) -> VisualSystem:
        """Read a saved system; with ``expected_sha256`` a file that changed is refused."""
        path = Path(path)
        if not path.is_file():
            raise CorruptFileError(f"visual system {path} does not exist")
        data = path.read_bytes()
        digest = hashlib.sha256(data).hexdigest()
        if expected_sha256 is not None and digest != expected_sha256:
            raise CorruptFileError(
                f"visual system {path} has SHA-256 {digest[:12]}..., but the run recorded "
                f"{expected_sha256[:12]}...; it was changed after the run started"
            )
        return cls.from_bytes(data, str(path))


def fit_visual_system(
    env: gym.Env,
    seed: int | np.random.SeedSequence | None = None,
    *,
    n_frames: int = 600,
    every: int = 20,
    n_keypoint_clusters: int = 10,
    detector: str = "sift",
    max_keypoints: int | None = 200,
    n_clusters: int = 16,
    **featurizer_options: Any,
) -> VisualSystem:
    """Fit the codebook and then the collapser on ``env`` by random play (paper section 5.1).

    The codebook is fit on every ``every``-th of ``n_frames`` frames; the collapser (k-means
    with ``n_clusters`` centres) on the features of every ``every``-th frame of another
    ``n_frames``. The same seed gives the same system, bit for bit.
    """
    seed_seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    codebook_seq, states_seq, kmeans_seq = seed_seq.spawn(3)
    featurizer = fit_visual_featurizer(
        env,
        n_frames=n_frames,
        every=every,
        n_keypoint_clusters=n_keypoint_clusters,
        detector=detector,
        max_keypoints=max_keypoints,
        seed=codebook_seq,
        **featurizer_options,
    )
    frames = exploration_frames(env, n_frames, every, np.random.default_rng(states_seq))
    states = np.asarray([featurizer(obs) for obs in frames])
    collapser = StateCollapser(n_clusters).fit(states, np.random.default_rng(kmeans_seq))
    return VisualSystem(featurizer, collapser)
