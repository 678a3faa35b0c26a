"""The paper's visual state features: grid key-point distances, the occupancy grid and a bias.

Paper, section 5.1: "for each new frame the agent receives, it partitions the frame into a 3 x 3
grid. For each partition, the agent finds the key point that is most similar to each of the
key-point centers, and computes its distance." With ``k`` centres that is ``9 k`` features, cell
by cell in row-major order (top-left cell first, its ``k`` distances in centre order). The 36
binary cells of the 4 x 3 x 3 occupancy grid follow as 0/1 floats, then a bias of 1.0: 127
features for ``k = 10``, as in the paper.

A key point belongs to the cell that holds its position. A cell without key points (plain sky)
gets the codebook's ``empty_distance`` for every centre (see :class:`geql.vision.Codebook`).

The registry's ``visual`` featurizer is built here too (:class:`VisualParams`,
:func:`build_visual_featurizer`), beside the class it builds: :mod:`geql.featurizers` below
holds only what every featurizer shares, so the two do not import each other.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from geql.config import Interval, hyper
from geql.errors import ConfigError, EnvironmentMismatchError
from geql.featurizers import Featurizer
from geql.registry import BuildContext
from geql.vision.codebook import exploration_frames, fit_codebook, squared_distances
from geql.vision.keypoints import DEFAULT_CONTRAST_THRESHOLD, DESCRIPTOR_SIZES, KeypointDetector

# SIFT's cost is mostly its scale-space pyramid, but descriptors and distances still grow with the
# number of key points; 200 keeps the strongest ones on the paper's 320 x 240 frames (benchmark).
DEFAULT_MAX_KEYPOINTS = 200
DEFAULT_CACHE_SIZE = 4096
# The arrays of ``VisualFeaturizer.to_arrays`` (``max_keypoints`` 0 and ``frame_shape`` empty for
# None).
SAVED_ARRAYS = (
    "codebook",
    "empty_distance",
    "detector",
    "max_keypoints",
    "contrast_threshold",
    "grid_shape",
    "n_occupancy",
    "frame_shape",
    "cache_size",
)


def grid_distances(
    points: np.ndarray,
    descriptors: np.ndarray,
    centres: np.ndarray,
    frame_size: tuple[int, int],
    empty_distance: float,
    grid_shape: tuple[int, int] = (3, 3),
) -> np.ndarray:
    """The ``rows * cols * k`` grid distance features of one frame's key points.

    ``points`` (n, 2) are (x, y) pixel positions in a frame of ``frame_size = (width, height)``;
    ``descriptors`` (n, d) belong to them, ``centres`` (k, d) are the codebook.
    """
    rows, cols = grid_shape
    k = len(centres)
    out = np.full((rows * cols, k), float(empty_distance))
    if len(points) == 0:
        return out.ravel()
    width, height = frame_size
    col = np.clip((points[:, 0] * (cols / width)).astype(np.intp), 0, cols - 1)
    row = np.clip((points[:, 1] * (rows / height)).astype(np.intp), 0, rows - 1)
    cell = row * cols + col
    sq = squared_distances(descriptors, centres)
    # Group the key points by cell and take each group's minimum in one reduceat.
    order = np.argsort(cell, kind="stable")
    counts = np.bincount(cell, minlength=rows * cols)
    present = counts > 0
    starts = (np.cumsum(counts) - counts)[present]
    out[present] = np.sqrt(np.minimum.reduceat(sq[order], starts, axis=0))
    return out.ravel()


def _positive_int(name: str, value: Any, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ConfigError(f"{name} must be an int >= {minimum}, got {value!r}")
    return int(value)


class VisualFeaturizer(Featurizer):
    """``obs -> float64 (9 k + n_occupancy + 1,)``: grid key-point distances, occupancy, bias.

    Parameters
    ----------
    codebook:
        ``(k, d)`` key-point centres; ``d`` is the detector's descriptor size (128 for SIFT, 256
        for ORB). Usually fitted by :func:`fit_visual_featurizer`.
    empty_distance:
        The distance feature of a grid cell without key points (finite, >= 0).
    detector:
        ``"sift"`` or ``"orb"`` (see :mod:`geql.vision.keypoints`).
    max_keypoints:
        At most this many key points per frame, the strongest; ``None`` for the detector's own
        default (no cap for SIFT, 500 for ORB).
    contrast_threshold:
        SIFT's key-point contrast threshold (see :class:`geql.vision.KeypointDetector`).
    grid_shape:
        ``(rows, cols)`` of the frame partition; the paper's is 3 x 3.
    n_occupancy:
        The size of the observation's ``"occupancy"`` part (36 for the voxel tasks), appended as
        0/1 floats. With 0 the observation may also be a bare RGB frame.
    frame_shape:
        ``(height, width)`` the codebook was fitted at; other frame sizes are refused, because
        key-point scales, and so descriptors, change with resolution. ``None`` accepts any size.
    cache_size:
        Remember the visual features of this many distinct frames (keyed by a SHA-256 hash of the
        pixels), so a scene seen again costs a hash instead of a detection: the Visual Grid World
        has only 36 views. 0 turns the cache off. It changes no output.
    """

    def __init__(
        self,
        codebook: np.ndarray,
        empty_distance: float,
        detector: str = "sift",
        max_keypoints: int | None = DEFAULT_MAX_KEYPOINTS,
        contrast_threshold: float = DEFAULT_CONTRAST_THRESHOLD,
        grid_shape: tuple[int, int] = (3, 3),
        n_occupancy: int = 36,
        frame_shape: tuple[int, int] | None = None,
        cache_size: int = DEFAULT_CACHE_SIZE,
    ) -> None:
        self.keypoints = KeypointDetector(detector, max_keypoints, contrast_threshold)
        self.contrast_threshold = self.keypoints.contrast_threshold
        self.detector = self.keypoints.detector
        self.max_keypoints = self.keypoints.max_keypoints
        centres = np.asarray(codebook)
        d = DESCRIPTOR_SIZES[detector]
        if centres.ndim != 2 or centres.shape[0] < 1 or centres.shape[1] != d:
            raise ConfigError(
                f"a {detector} codebook must have shape (k >= 1, {d}), got {centres.shape}"
            )
        if not np.issubdtype(centres.dtype, np.number) or not np.isfinite(centres).all():
            raise ConfigError("the codebook must hold finite numbers")
        empty = float(empty_distance)
        if not np.isfinite(empty) or empty < 0:
            raise ConfigError(f"empty_distance must be finite and >= 0, got {empty_distance!r}")
        if len(grid_shape) != 2:
            raise ConfigError(f"grid_shape must be (rows, cols), got {grid_shape!r}")
        rows = _positive_int("grid_shape rows", grid_shape[0])
        cols = _positive_int("grid_shape cols", grid_shape[1])
        self.codebook = np.ascontiguousarray(centres, dtype=np.float64)
        self.empty_distance = empty
        self.grid_shape = (rows, cols)
        self.n_occupancy = _positive_int("n_occupancy", n_occupancy, minimum=0)
        if frame_shape is not None:
            if len(frame_shape) != 2:
                raise ConfigError(f"frame_shape must be (height, width), got {frame_shape!r}")
            frame_shape = (
                _positive_int("frame height", frame_shape[0]),
                _positive_int("frame width", frame_shape[1]),
            )
        self.frame_shape = frame_shape
        self.cache_size = _positive_int("cache_size", cache_size, minimum=0)
        self._cache: OrderedDict[bytes, np.ndarray] = OrderedDict()
        self.n_keypoint_clusters = len(self.codebook)
        n_visual = rows * cols * self.n_keypoint_clusters
        super().__init__(self._transform, n_visual + self.n_occupancy + 1, None, "visual")

    def _frame_and_occupancy(self, obs: Any) -> tuple[np.ndarray, np.ndarray | None]:
        if isinstance(obs, Mapping):
            if "rgb" not in obs:
                raise EnvironmentMismatchError(
                    f"the visual featurizer needs a Dict observation with an 'rgb' frame, got "
                    f"keys {sorted(map(str, obs))}"
                )
            if self.n_occupancy == 0:
                return np.asarray(obs["rgb"]), None
            if "occupancy" not in obs:
                raise EnvironmentMismatchError(
                    f"the visual featurizer needs an 'occupancy' part of {self.n_occupancy} cells "
                    f"beside 'rgb', got keys {sorted(map(str, obs))}"
                )
            occupancy = np.asarray(obs["occupancy"], dtype=np.float64).ravel()
            if occupancy.size != self.n_occupancy:
                raise EnvironmentMismatchError(
                    f"the occupancy grid has {occupancy.size} cells, expected {self.n_occupancy}"
                )
            return np.asarray(obs["rgb"]), occupancy
        if self.n_occupancy:
            raise EnvironmentMismatchError(
                "the visual featurizer needs a Dict observation with 'rgb' and 'occupancy' parts, "
                f"got {type(obs).__name__}"
            )
        return np.asarray(obs), None

    def visual_features(self, rgb: np.ndarray) -> np.ndarray:
        """The ``rows * cols * k`` grid distance features of one RGB frame."""
        if self.frame_shape is not None and tuple(np.shape(rgb)[:2]) != self.frame_shape:
            raise EnvironmentMismatchError(
                f"the codebook was fitted on {self.frame_shape[0]} x {self.frame_shape[1]} "
                f"(height x width) frames, got {np.shape(rgb)[:2]}"
            )
        key = None
        if self.cache_size:
            frame = np.ascontiguousarray(rgb)
            digest = hashlib.sha256(frame.data)
            digest.update(repr(frame.shape).encode())
            key = digest.digest()
            hit = self._cache.get(key)
            if hit is not None:
                self._cache.move_to_end(key)
                return hit.copy()
        points, descriptors = self.keypoints.detect(rgb)
        height, width = np.shape(rgb)[:2]
        features = grid_distances(
            points,
            descriptors,
            self.codebook,
            (width, height),
            self.empty_distance,
            self.grid_shape,
        )
        if key is not None:
            self._cache[key] = features.copy()
            if len(self._cache) > self.cache_size:
                self._cache.popitem(last=False)
        return features

    def _transform(self, obs: Any) -> np.ndarray:
        rgb, occupancy = self._frame_and_occupancy(obs)
        parts = [self.visual_features(rgb)]
        if occupancy is not None:
            parts.append(occupancy)
        parts.append(np.ones(1))
        return np.concatenate(parts)

    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        """The codebook and settings as numpy arrays, for an ``.npz`` file (no pickle)."""
        max_kp = self.max_keypoints
        return {
            f"{prefix}codebook": self.codebook.copy(),
            f"{prefix}empty_distance": np.array(self.empty_distance),
            f"{prefix}detector": np.array(self.detector),
            f"{prefix}max_keypoints": np.array(0 if max_kp is None else max_kp),
            f"{prefix}contrast_threshold": np.array(self.contrast_threshold),
            f"{prefix}grid_shape": np.array(self.grid_shape),
            f"{prefix}n_occupancy": np.array(self.n_occupancy),
            f"{prefix}frame_shape": np.array(self.frame_shape or (), dtype=np.int64),
            f"{prefix}cache_size": np.array(self.cache_size),
        }

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray], prefix: str = "") -> VisualFeaturizer:
        """The featurizer saved by :meth:`to_arrays`; a ConfigError if the arrays do not fit."""
        missing = [f"{prefix}{n}" for n in SAVED_ARRAYS if f"{prefix}{n}" not in arrays]
        if missing:
            raise ConfigError(f"saved visual featurizer lacks arrays {missing}")
        get = {n: np.asarray(arrays[f"{prefix}{n}"]) for n in SAVED_ARRAYS}
        try:
            max_keypoints = int(get["max_keypoints"].item())
            settings = {
                "detector": str(get["detector"].item()),
                "max_keypoints": max_keypoints if max_keypoints else None,
                "contrast_threshold": float(get["contrast_threshold"].item()),
                "grid_shape": tuple(int(v) for v in get["grid_shape"].ravel()),
                "n_occupancy": int(get["n_occupancy"].item()),
                "frame_shape": tuple(int(v) for v in get["frame_shape"].ravel()) or None,
                "cache_size": int(get["cache_size"].item()),
            }
            empty_distance = float(get["empty_distance"].item())
        except (ValueError, TypeError) as error:
            raise ConfigError(f"saved visual featurizer settings are malformed: {error}") from None
        return cls(get["codebook"], empty_distance, **settings)

    def __repr__(self) -> str:
        return (
            f"VisualFeaturizer({self.detector!r}, k={self.n_keypoint_clusters}, "
            f"n_features={self.n_features})"
        )


def fit_visual_featurizer(
    env: gym.Env,
    n_frames: int = 600,
    every: int = 20,
    n_keypoint_clusters: int = 10,
    detector: str = "sift",
    seed: int | np.random.SeedSequence | None = None,
    max_keypoints: int | None = DEFAULT_MAX_KEYPOINTS,
    contrast_threshold: float = DEFAULT_CONTRAST_THRESHOLD,
    n_init: int = 3,
    cache_size: int = DEFAULT_CACHE_SIZE,
) -> VisualFeaturizer:
    """Fit the paper's visual system on ``env`` by random exploration (section 5.1).

    A uniform random policy runs for ``n_frames`` frames (the paper's five minutes at two actions
    per second are 600), keeping every ``every``-th (the paper's 20th); key points are detected
    on the kept frames and k-means (``n_init`` restarts) clusters all their descriptors into
    ``n_keypoint_clusters`` centres. ``seed`` drives the exploration, its resets and k-means, so
    the same seed gives the same codebook. The other arguments are :class:`VisualFeaturizer`'s.
    """
    n_frames = _positive_int("n_frames", n_frames)
    every = _positive_int("every", every)
    k = _positive_int("n_keypoint_clusters", n_keypoint_clusters)
    n_init = _positive_int("n_init", n_init)
    keypoints = KeypointDetector(detector, max_keypoints, contrast_threshold)
    space = env.observation_space
    if not isinstance(space, spaces.Dict) or "rgb" not in space.spaces:
        raise EnvironmentMismatchError(
            f"the visual featurizer needs a Dict observation space with an 'rgb' frame, got {space}"
        )
    frame_shape = tuple(int(v) for v in space["rgb"].shape[:2])
    n_occupancy = int(np.prod(space["occupancy"].shape)) if "occupancy" in space.spaces else 0

    rng = np.random.default_rng(seed)
    kmeans_seed = int(rng.integers(2**31 - 1))
    frames = exploration_frames(env, n_frames, every, rng)
    descriptors = [keypoints.detect(obs["rgb"])[1] for obs in frames]
    codebook = fit_codebook(np.concatenate(descriptors), k, kmeans_seed, n_init=n_init)
    return VisualFeaturizer(
        codebook.centres,
        codebook.empty_distance,
        detector=detector,
        max_keypoints=max_keypoints,
        contrast_threshold=contrast_threshold,
        n_occupancy=n_occupancy,
        frame_shape=frame_shape,
        cache_size=cache_size,
    )


AT_LEAST_1 = Interval(1, 10**6)

# The detector ``featurizer="visual"`` uses when ``vision_detector`` is None, its default: ORB,
# which the Visual Hill Climbing figures run. On Visual Grid World ORB and SIFT give the same
# results (benchmarks/ablation_visual_grid.py), and ORB costs a fraction of SIFT per frame
# (benchmarks/bench_visual_learning.py); SIFT stays one setting away. The default is None rather
# than "orb" so that a spec's results identity, which leaves out parameters at their declared
# defaults, is what it was: a spec naming no detector fits its shared visual system with SIFT
# still (geql.experiments.shared.SPEC_DETECTOR), and one naming "orb" keeps saying so.
DEFAULT_DETECTOR = "orb"


@dataclass(frozen=True)
class VisualParams:
    """The ``visual`` featurizer's settings (paper section 5.1).

    ``vision_detector`` is ``"sift"``, ``"orb"`` or None (the default): ORB
    (``DEFAULT_DETECTOR``), the detector the Visual Hill Climbing figures run; ``detector`` is
    the one used.
    """

    vision_frames: int = hyper(600, "random-play frames to fit on", interval=AT_LEAST_1, kind=int)
    vision_every: int = hyper(20, "keep every k-th frame", interval=AT_LEAST_1, kind=int)
    vision_clusters: int = hyper(10, "keypoint codebook size", interval=AT_LEAST_1, kind=int)
    vision_detector: str | None = hyper(
        None,
        "keypoint detector (None: orb)",
        options=("sift", "orb"),
        kind=str,
        nullable=True,
    )
    vision_max_keypoints: int = hyper(
        200, "strongest key points kept per frame", interval=AT_LEAST_1, kind=int
    )

    @property
    def detector(self) -> str:
        """The key-point detector used: ``vision_detector``, or ORB when that is None."""
        return self.vision_detector or DEFAULT_DETECTOR


def build_visual_featurizer(params: VisualParams, context: BuildContext) -> VisualFeaturizer:
    """The paper's keypoint featurizer: restored from saved arrays, or fit on the env now."""
    if not context.fit:
        return VisualFeaturizer.from_arrays(context.arrays, prefix="featurizer_")
    return fit_visual_featurizer(
        context.env,
        n_frames=params.vision_frames,
        every=params.vision_every,
        n_keypoint_clusters=params.vision_clusters,
        detector=params.detector,
        max_keypoints=params.vision_max_keypoints,
        seed=context.seed_sequence(13),
    )
