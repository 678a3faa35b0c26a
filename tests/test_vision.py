"""The vision pipeline: key points, codebook, grid distance features (paper section 5.1)."""

from __future__ import annotations

import io

import cv2
import gymnasium as gym
import numpy as np
import pytest

import geql.envs  # noqa: F401  (registers the env ids)
from geql.envs.visual_grid import GOAL_CELL, VisualGridWorldEnv
from geql.errors import ConfigError, EnvironmentMismatchError
from geql.featurizers import Featurizer
from geql.vision import (
    KeypointDetector,
    VisualFeaturizer,
    fit_codebook,
    fit_visual_featurizer,
    grid_distances,
)
from geql.vision.codebook import squared_distances

SMALL = {"width": 160, "height": 120}


@pytest.fixture(scope="module")
def grid_env() -> gym.Env:
    return gym.make("geql/VisualGridWorld-v0", **SMALL)


@pytest.fixture(scope="module")
def featurizer(grid_env: gym.Env) -> VisualFeaturizer:
    return fit_visual_featurizer(grid_env, n_frames=40, every=4, n_keypoint_clusters=10, seed=3)


def checkerboard_frame(x0: int, y0: int, size: int = 240, squares: int = 6) -> np.ndarray:
    """A 320 x 240 grey frame with one small checkerboard whose top-left corner is (x0, y0)."""
    frame = np.full((size, 320, 3), 128, dtype=np.uint8)
    side = 12
    for r in range(squares):
        for c in range(squares):
            color = (255, 255, 255) if (r + c) % 2 else (0, 0, 0)
            top_left = (x0 + c * side, y0 + r * side)
            bottom_right = (x0 + (c + 1) * side - 1, y0 + (r + 1) * side - 1)
            cv2.rectangle(frame, top_left, bottom_right, color, thickness=-1)
    return frame


def test_shapes_and_featurizer_interface(featurizer: VisualFeaturizer, grid_env: gym.Env) -> None:
    assert isinstance(featurizer, Featurizer)
    assert featurizer.n_features == 9 * 10 + 36 + 1 == 127
    assert featurizer.name == "visual"
    assert featurizer.n_states is None
    assert featurizer.codebook.shape == (10, 128)
    obs, _ = grid_env.reset(seed=0)
    x = featurizer(obs)
    assert x.shape == (127,) and x.dtype == np.float64
    assert np.isfinite(x).all()
    np.testing.assert_array_equal(x[90:126], obs["occupancy"].astype(np.float64))
    assert x[-1] == 1.0
    assert (x[:90] >= 0).all() and (x[:90] <= featurizer.empty_distance).all()


def test_same_frame_and_same_seed_give_the_same_output(
    featurizer: VisualFeaturizer, grid_env: gym.Env
) -> None:
    obs, _ = grid_env.reset(seed=0)
    uncached = VisualFeaturizer.from_arrays(featurizer.to_arrays())
    uncached.cache_size = 0
    first = featurizer(obs)
    np.testing.assert_array_equal(first, featurizer(obs))  # a cache hit
    np.testing.assert_array_equal(first, uncached(obs))
    np.testing.assert_array_equal(first, uncached(obs))
    again = fit_visual_featurizer(grid_env, n_frames=40, every=4, seed=3)
    np.testing.assert_array_equal(again.codebook, featurizer.codebook)
    assert again.empty_distance == featurizer.empty_distance
    other = fit_visual_featurizer(grid_env, n_frames=40, every=4, seed=4)
    assert not np.array_equal(other.codebook, featurizer.codebook)
    sequence = np.random.SeedSequence(11)
    fits = [fit_visual_featurizer(grid_env, n_frames=20, every=4, seed=sequence) for _ in "ab"]
    np.testing.assert_array_equal(fits[0].codebook, fits[1].codebook)


def test_cache_is_bounded_and_changes_nothing(featurizer: VisualFeaturizer) -> None:
    centres, empty = featurizer.codebook, featurizer.empty_distance
    small = VisualFeaturizer(centres, empty, n_occupancy=0, cache_size=2)
    uncached = VisualFeaturizer(centres, empty, n_occupancy=0, cache_size=0)
    frames = [checkerboard_frame(20 + 30 * i, 20) for i in range(4)]
    expected = [uncached.visual_features(f) for f in frames]
    for _ in range(2):
        for frame, want in zip(frames, expected, strict=True):
            np.testing.assert_array_equal(small.visual_features(frame), want)
    assert len(small._cache) == 2


def test_round_trip_through_npz(featurizer: VisualFeaturizer, grid_env: gym.Env) -> None:
    buffer = io.BytesIO()
    np.savez(buffer, **featurizer.to_arrays(prefix="featurizer_"))
    buffer.seek(0)
    with np.load(buffer, allow_pickle=False) as arrays:
        same = VisualFeaturizer.from_arrays(dict(arrays), prefix="featurizer_")
    assert same.n_features == featurizer.n_features
    assert same.frame_shape == featurizer.frame_shape == (120, 160)
    assert same.detector == "sift" and same.max_keypoints == featurizer.max_keypoints
    orb = VisualFeaturizer(np.zeros((3, 256)), 2.0, "orb", None, 0.05, (2, 4), 0, None, 7)
    again = VisualFeaturizer.from_arrays(orb.to_arrays())
    assert again.to_arrays().keys() == orb.to_arrays().keys()
    for key, value in orb.to_arrays().items():
        np.testing.assert_array_equal(again.to_arrays()[key], value)
    assert (again.max_keypoints, again.frame_shape, again.grid_shape) == (None, None, (2, 4))
    obs, _ = grid_env.reset(seed=0)
    for action in (0, 1, 1):
        np.testing.assert_array_equal(same(obs), featurizer(obs))
        obs, *_ = grid_env.step(action)


def test_bad_saved_arrays_raise_config_error(featurizer: VisualFeaturizer) -> None:
    good = featurizer.to_arrays(prefix="f_")
    with pytest.raises(ConfigError, match="lacks"):
        VisualFeaturizer.from_arrays({k: v for k, v in good.items() if k != "f_codebook"}, "f_")
    with pytest.raises(ConfigError, match="codebook"):
        VisualFeaturizer.from_arrays(good | {"f_codebook": np.zeros((10, 64))}, "f_")
    with pytest.raises(ConfigError, match="finite"):
        VisualFeaturizer.from_arrays(good | {"f_codebook": np.full((10, 128), np.nan)}, "f_")
    with pytest.raises(ConfigError, match="empty_distance"):
        VisualFeaturizer.from_arrays(good | {"f_empty_distance": np.array(np.inf)}, "f_")
    with pytest.raises(ConfigError, match="detector"):
        VisualFeaturizer.from_arrays(good | {"f_detector": np.array("surf")}, "f_")
    with pytest.raises(ConfigError, match="malformed"):
        VisualFeaturizer.from_arrays(good | {"f_n_occupancy": np.arange(3)}, "f_")
    with pytest.raises(ConfigError, match="malformed"):
        VisualFeaturizer.from_arrays(good | {"f_max_keypoints": np.array("many")}, "f_")


def test_empty_distance_is_the_largest_fitted_distance() -> None:
    rng = np.random.default_rng(0)
    descriptors = rng.normal(size=(300, 128)) * 20
    codebook = fit_codebook(descriptors, 5, seed=1)
    brute = max(np.linalg.norm(d - c) for d in descriptors for c in codebook.centres)
    assert codebook.empty_distance == pytest.approx(brute, rel=1e-9)
    # A cell without key points gets it for every centre; a cell with one gets true distances.
    points = np.array([[10.0, 10.0]])  # the top-left cell of a 90 x 90 frame
    out = grid_distances(points, descriptors[:1], codebook.centres, (90, 90), 7.5)
    np.testing.assert_allclose(
        out[:5], np.linalg.norm(codebook.centres - descriptors[0], axis=1), rtol=1e-9
    )
    np.testing.assert_array_equal(out[5:], 7.5)


def test_sky_only_frame_gives_finite_features(featurizer: VisualFeaturizer) -> None:
    sky = np.zeros((120, 160, 3), dtype=np.uint8)
    sky[:] = (135, 190, 240)
    obs = {"rgb": sky, "occupancy": np.zeros(36, dtype=np.int8)}
    x = featurizer(obs)
    assert np.isfinite(x).all()
    np.testing.assert_array_equal(x[:90], featurizer.empty_distance)
    np.testing.assert_array_equal(x[90:], np.r_[np.zeros(36), 1.0])


def test_grid_distances_match_a_per_keypoint_loop() -> None:
    rng = np.random.default_rng(5)
    width, height, k = 320, 240, 4
    points = np.column_stack([rng.uniform(0, width, 60), rng.uniform(0, height, 60)])
    points[:3] = [[width / 3, 0.0], [2 * width / 3, height / 3], [width - 1e-9, height - 1e-9]]
    points = points[points[:, 0] > width / 3]  # leave the left column of cells empty
    descriptors = rng.normal(size=(len(points), 16))
    centres = rng.normal(size=(k, 16))
    expected = np.full((9, k), 99.0)
    for (x, y), d in zip(points, descriptors, strict=True):
        cell = int(y // (height / 3)) * 3 + int(x // (width / 3))
        expected[cell] = np.minimum(expected[cell], np.linalg.norm(centres - d, axis=1))
    out = grid_distances(points, descriptors, centres, (width, height), 99.0)
    np.testing.assert_allclose(out, expected.ravel(), rtol=1e-9)
    assert (out.reshape(9, k)[[0, 3, 6]] == 99.0).all()


@pytest.mark.parametrize(("x0", "y0", "cell"), [(20, 12, 0), (130, 90, 4), (230, 170, 8)])
def test_checkerboard_keypoints_land_in_their_cell(x0: int, y0: int, cell: int) -> None:
    frame = checkerboard_frame(x0, y0)
    detector = KeypointDetector("sift")
    points, descriptors = detector.detect(frame)
    assert len(points) > 5
    codebook = fit_codebook(descriptors, 3, seed=0)
    featurizer = VisualFeaturizer(
        codebook.centres, codebook.empty_distance, n_occupancy=0, max_keypoints=None
    )
    x = featurizer(frame).reshape(-1)[:-1].reshape(9, 3)
    assert (x[cell] < codebook.empty_distance).all()
    np.testing.assert_array_equal(np.delete(x, cell, axis=0), codebook.empty_distance)


def test_grid_world_cells_look_different(featurizer: VisualFeaturizer) -> None:
    env = VisualGridWorldEnv(**SMALL)
    rows = []
    for i in range(6):
        for j in range(6):
            obs, _ = env.reset(seed=0)
            info = {"cell": (0, 0)}
            for action in [1] * i + [0] * j:  # east, then north
                obs, _, _, _, info = env.step(action)
            assert info["cell"] == (i, j)
            rows.append(featurizer(obs))
    assert info["cell"] == GOAL_CELL
    X = np.array(rows)
    gaps = np.sqrt(((X[:, None, :] - X[None, :, :]) ** 2).sum(axis=-1))
    pairs = gaps[np.triu_indices(len(X), 1)]
    assert (pairs > 1e-6).mean() >= 0.9


def test_orb_descriptors_are_bits_and_distances_hamming(grid_env: gym.Env) -> None:
    orb = fit_visual_featurizer(grid_env, n_frames=40, every=4, detector="orb", seed=3)
    assert orb.codebook.shape == (10, 256)
    assert ((orb.codebook > -1e-9) & (orb.codebook < 1 + 1e-9)).all()  # bit frequencies
    obs, _ = grid_env.reset(seed=0)
    points, bits = orb.keypoints.detect(obs["rgb"])
    assert len(points) > 0 and set(np.unique(bits)) <= {0.0, 1.0}
    hamming = (bits[:1] != bits[1:2]).sum()
    assert squared_distances(bits[:1], bits[1:2])[0, 0] == hamming
    x = orb(obs)
    assert x.shape == (127,) and np.isfinite(x).all()


def test_bad_hyperparameters_raise_config_error(grid_env: gym.Env) -> None:
    for kwargs, pattern in [
        ({"n_keypoint_clusters": 0}, "n_keypoint_clusters"),
        ({"detector": "surf"}, "detector"),
        ({"every": 0}, "every"),
        ({"n_frames": 0}, "n_frames"),
        ({"max_keypoints": 0}, "max_keypoints"),
        ({"contrast_threshold": 0.0}, "contrast_threshold"),
    ]:
        with pytest.raises(ConfigError, match=pattern):
            fit_visual_featurizer(grid_env, **kwargs)
    with pytest.raises(ConfigError, match="at least 500 descriptors"):
        fit_visual_featurizer(grid_env, n_frames=1, every=1, n_keypoint_clusters=500, seed=0)
    centres = np.zeros((2, 128))
    with pytest.raises(ConfigError, match="grid_shape"):
        VisualFeaturizer(centres, 1.0, grid_shape=(3, 0))
    with pytest.raises(ConfigError, match="cache_size"):
        VisualFeaturizer(centres, 1.0, cache_size=-1)


def test_wrong_observations_raise_environment_mismatch(featurizer: VisualFeaturizer) -> None:
    occupancy = np.zeros(36, dtype=np.int8)
    frame = np.zeros((120, 160, 3), dtype=np.uint8)
    with pytest.raises(EnvironmentMismatchError, match="'rgb'"):
        featurizer({"image": frame, "occupancy": occupancy})
    with pytest.raises(EnvironmentMismatchError, match="'occupancy'"):
        featurizer({"rgb": frame})
    with pytest.raises(EnvironmentMismatchError, match="Dict observation"):
        featurizer(frame)
    with pytest.raises(EnvironmentMismatchError, match="120 x 160"):
        featurizer({"rgb": np.zeros((240, 320, 3), np.uint8), "occupancy": occupancy})
    with pytest.raises(EnvironmentMismatchError, match="uint8"):
        featurizer({"rgb": frame.astype(np.float32), "occupancy": occupancy})
    with pytest.raises(EnvironmentMismatchError, match="rgb"):
        fit_visual_featurizer(gym.make("geql/NChain-v0"))
