"""The paper's vision pipeline (section 5.1): key points, a k-means codebook, grid features.

``fit_visual_featurizer(env, ...)`` explores ``env`` at random, detects key points on every
``every``-th frame and clusters their descriptors; the :class:`VisualFeaturizer` it returns maps a
``{"rgb", "occupancy"}`` observation to ``9 k`` grid key-point distances, the occupancy grid and a
bias.
"""

from geql.vision.codebook import Codebook, exploration_frames, fit_codebook
from geql.vision.features import VisualFeaturizer, fit_visual_featurizer, grid_distances
from geql.vision.keypoints import DETECTORS, KeypointDetector

__all__ = [
    "DETECTORS",
    "Codebook",
    "KeypointDetector",
    "VisualFeaturizer",
    "exploration_frames",
    "fit_codebook",
    "fit_visual_featurizer",
    "grid_distances",
]
