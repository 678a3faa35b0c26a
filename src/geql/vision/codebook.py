"""The key-point codebook: k-means centres of descriptors seen during a random exploration.

Paper, section 5.1: the agent explores at random for five minutes (600 frames at two actions per
second), detects key points on every 20th frame, and runs k-means over all their descriptors.
:func:`exploration_frames` gathers the frames, :func:`fit_codebook` clusters the descriptors.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from geql.errors import ConfigError, EnvironmentMismatchError


@dataclass(frozen=True)
class Codebook:
    """``centres`` (k, d) of the descriptor clusters, and ``empty_distance``.

    ``empty_distance`` is the largest centre-to-descriptor distance over the descriptors the
    codebook was fitted on. A grid cell without key points takes it as its distance to every
    centre: "nothing there" reads as "as unlike the centre as anything seen", and stays finite.
    """

    centres: np.ndarray
    empty_distance: float

    @property
    def n_clusters(self) -> int:
        """The number of centres ``k``."""
        return int(self.centres.shape[0])


def squared_distances(descriptors: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """``(n, k)`` squared Euclidean distances, clipped at 0 against rounding."""
    cross = descriptors @ centres.T
    sq = np.einsum("ij,ij->i", descriptors, descriptors)[:, None] - 2.0 * cross
    sq += np.einsum("ij,ij->i", centres, centres)[None, :]
    return np.maximum(sq, 0.0)


def fit_codebook(descriptors: np.ndarray, n_clusters: int, seed: int, n_init: int = 3) -> Codebook:
    """k-means over ``descriptors`` (n, d) into ``n_clusters`` centres (sklearn, one thread)."""
    from sklearn.cluster import KMeans
    from threadpoolctl import threadpool_limits

    if n_clusters < 1:
        raise ConfigError(f"n_clusters must be >= 1, got {n_clusters}")
    X = np.asarray(descriptors, dtype=np.float64)
    if X.ndim != 2 or len(X) < n_clusters:
        raise ConfigError(
            f"k-means into {n_clusters} centres needs at least {n_clusters} descriptors, got "
            f"{len(X)}; explore for more frames or lower the number of clusters"
        )
    # One thread: experiment workers already use every core, and OpenMP's start-up on a busy
    # machine costs more than this small fit.
    with threadpool_limits(1):
        kmeans = KMeans(n_clusters=n_clusters, n_init=n_init, random_state=seed).fit(X)
    centres = np.ascontiguousarray(kmeans.cluster_centers_, dtype=np.float64)
    empty = float(np.sqrt(squared_distances(X, centres).max()))
    return Codebook(centres, empty)


def exploration_frames(
    env: gym.Env, n_frames: int, every: int, rng: np.random.Generator
) -> list[Any]:
    """Observations of a uniform random policy: every ``every``-th of ``n_frames`` frames.

    Frames are counted over the whole exploration, starting with the first reset's frame, which
    is kept. A step that ends an episode is followed at once by a reset, whose frame takes its
    place. Each reset is seeded from ``rng`` and every action is drawn from it, so the frames
    depend only on ``rng``. Dict observations are copied, in case the env reuses its buffers.
    """
    if n_frames < 1:
        raise ConfigError(f"n_frames must be >= 1, got {n_frames}")
    if every < 1:
        raise ConfigError(f"every must be >= 1, got {every}")
    if not isinstance(env.action_space, spaces.Discrete):
        raise EnvironmentMismatchError(
            f"random exploration needs a Discrete action space, got {env.action_space}"
        )
    n_actions, start = int(env.action_space.n), int(env.action_space.start)
    kept = []
    obs, _ = env.reset(seed=int(rng.integers(2**31 - 1)))
    for frame in range(n_frames):
        if frame % every == 0:
            kept.append({k: np.array(v) for k, v in obs.items()} if isinstance(obs, dict) else obs)
        if frame == n_frames - 1:
            break
        obs, _, terminated, truncated, _ = env.step(start + int(rng.integers(n_actions)))
        if terminated or truncated:
            obs, _ = env.reset(seed=int(rng.integers(2**31 - 1)))
    return kept
