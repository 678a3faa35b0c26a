"""Key-point detection on RGB frames: SIFT or ORB, through OpenCV.

The paper (section 5.1, "Visual System") detects SURF key points. SURF is patented and lives in
OpenCV's non-free contrib module, which ``opencv-python-headless`` does not ship. The closest
detector here is SIFT: like SURF it finds blobs over a scale space and describes each with a
float vector of gradient histograms (128 values, where SURF has 64), which k-means and Euclidean
distances treat the same way.

ORB is the fast one (far cheaper per frame, see ``benchmarks/bench_vision.py``) and what
``featurizer="visual"`` uses unless told otherwise (``geql.vision.features.DEFAULT_DETECTOR``):
on Visual Grid World the two give the same results, and the Visual Hill Climbing figures run
ORB. Its 256-bit binary descriptors are unpacked into 0/1 float vectors, so the squared
Euclidean distance between two of them is exactly their Hamming distance, and k-means centres
(bit frequencies) and the grid distances need no special case.
"""

from __future__ import annotations

import cv2
import numpy as np

from geql.errors import ConfigError, EnvironmentMismatchError

DETECTORS = ("sift", "orb")
DESCRIPTOR_SIZES = {"sift": 128, "orb": 256}
# OpenCV's ORB needs a positive cap; this is its own default.
ORB_DEFAULT_CAP = 500
DEFAULT_CONTRAST_THRESHOLD = 0.02


class KeypointDetector:
    """Finds key points on an RGB frame and returns their positions and descriptors.

    Parameters
    ----------
    detector:
        ``"sift"`` (float descriptors of 128 values) or ``"orb"`` (256 bits unpacked to 0/1
        floats, see the module docstring).
    max_keypoints:
        Keep at most this many key points per frame, the strongest by detector response.
        ``None`` means no cap for SIFT and OpenCV's default of 500 for ORB.
    contrast_threshold:
        SIFT only: the smallest contrast of a key point, relative to the frame's intensity range.
        OpenCV's default, 0.04, finds about 27 key points per frame in the hill climbing task,
        whose dusk and fog frames are dim, leaving 61% of the grid cells empty; 0.02 finds about
        115 (18% empty) for 1.5 times the time (``benchmarks/bench_vision.py``).
    """

    def __init__(
        self,
        detector: str = "sift",
        max_keypoints: int | None = None,
        contrast_threshold: float = DEFAULT_CONTRAST_THRESHOLD,
    ) -> None:
        if detector not in DETECTORS:
            raise ConfigError(f"detector must be one of {DETECTORS}, got {detector!r}")
        if max_keypoints is not None and (
            isinstance(max_keypoints, bool)
            or not isinstance(max_keypoints, int | np.integer)
            or max_keypoints < 1
        ):
            raise ConfigError(f"max_keypoints must be None or an int >= 1, got {max_keypoints!r}")
        contrast = float(contrast_threshold)
        if not 0.0 < contrast < 1.0:
            raise ConfigError(f"contrast_threshold must be in (0, 1), got {contrast_threshold!r}")
        self.detector = detector
        self.contrast_threshold = contrast
        self.max_keypoints = None if max_keypoints is None else int(max_keypoints)
        self.descriptor_size = DESCRIPTOR_SIZES[detector]
        if detector == "sift":
            self._cv = cv2.SIFT_create(
                nfeatures=self.max_keypoints or 0, contrastThreshold=contrast
            )
        else:
            self._cv = cv2.ORB_create(nfeatures=self.max_keypoints or ORB_DEFAULT_CAP)

    def detect(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Key points of one ``(H, W, 3)`` uint8 RGB frame.

        Returns ``points`` of shape ``(n, 2)`` (x, y in pixels, float64) and ``descriptors`` of
        shape ``(n, descriptor_size)`` (float64); ``n`` may be 0, for a frame of plain sky.
        """
        gray = to_gray(rgb)
        keypoints, raw = self._cv.detectAndCompute(gray, None)
        if raw is None or len(keypoints) == 0:
            return np.empty((0, 2)), np.empty((0, self.descriptor_size))
        points = np.array([kp.pt for kp in keypoints], dtype=np.float64)
        if self.detector == "orb":
            descriptors = np.unpackbits(raw, axis=1).astype(np.float64)
        else:
            descriptors = raw.astype(np.float64)
        if self.max_keypoints is not None and len(points) > self.max_keypoints:
            # SIFT keeps every key point tied with the last one it admits, so the cap can be
            # exceeded by a few; trim to the cap, strongest first, for a fixed bound on the cost.
            response = np.array([kp.response for kp in keypoints])
            keep = np.sort(np.argsort(-response, kind="stable")[: self.max_keypoints])
            points, descriptors = points[keep], descriptors[keep]
        return points, descriptors

    def __repr__(self) -> str:
        return (
            f"KeypointDetector({self.detector!r}, max_keypoints={self.max_keypoints}, "
            f"contrast_threshold={self.contrast_threshold})"
        )


def to_gray(rgb: np.ndarray) -> np.ndarray:
    """The uint8 grayscale of an ``(H, W, 3)`` uint8 RGB frame; EnvironmentMismatchError if not."""
    frame = np.asarray(rgb)
    if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
        raise EnvironmentMismatchError(
            f"the visual featurizer needs an (H, W, 3) uint8 RGB frame, got shape {frame.shape} "
            f"and dtype {frame.dtype}"
        )
    return cv2.cvtColor(np.ascontiguousarray(frame), cv2.COLOR_RGB2GRAY)
