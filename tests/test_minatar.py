"""MinAtar: its ids registered on demand, its featurizers, runs, model files and their safety."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import geql
from geql.cli.train import resolve_env_id
from geql.envs import MINATAR_IDS, register_on_demand
from geql.envs.minatar import GAMES, coords_featurizer, coords_names, flat_featurizer
from geql.errors import ConfigError, EnvironmentMismatchError, UnsafeFileError
from geql.experiments.backends import LocalBackend
from geql.experiments.runner import make_plan, run_experiment
from geql.experiments.specs import spec_from_dict
from geql.experiments.store import ResultStore
from geql.experiments.trials import run_trial
from geql.featurizers import default_featurizer

needs_minatar = pytest.mark.skipif(
    importlib.util.find_spec("minatar") is None, reason="needs pip install 'geql[minatar]'"
)
# Gymnasium calls v0 "out of date" because a v1 exists; MinAtar's v1 is the minimal action set,
# not a newer game.
pytestmark = pytest.mark.filterwarnings("ignore:.*is out of date:DeprecationWarning")


@pytest.fixture
def unregistered(monkeypatch: pytest.MonkeyPatch) -> None:
    """A process in which no MinAtar id is registered yet (restored afterwards)."""
    for env_id in MINATAR_IDS:
        if env_id in gym.registry:
            monkeypatch.delitem(gym.registry, env_id)


def frames(env_id: str, n: int, seed: int = 0) -> list[np.ndarray]:
    """``n`` observations of ``env_id`` under random actions."""
    register_on_demand(env_id)
    env = gym.make(env_id)
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    seen = [obs]
    while len(seen) < n:
        obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        seen.append(obs)
        if terminated or truncated:
            obs, _ = env.reset()
            seen.append(obs)
    env.close()
    return seen[:n]


# -- registration ----------------------------------------------------------------------------


def test_a_minatar_id_without_the_package_is_one_line_naming_the_extra(
    unregistered: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "minatar" else real(name, *a)
    )
    with pytest.raises(EnvironmentMismatchError, match=r"pip install 'geql\[minatar\]'") as error:
        register_on_demand("MinAtar/Breakout-v0")
    assert "\n" not in str(error.value)
    assert "MinAtar/Breakout-v0" not in gym.registry
    with pytest.raises(ConfigError, match=r"geql\[minatar\]"):
        make_plan(tiny_spec(), "quick")


def test_other_ids_are_left_to_gymnasium(unregistered: None) -> None:
    register_on_demand("MinAtar/Pong-v0")  # not a MinAtar game: nothing registered
    register_on_demand("CartPole-v1")
    assert not any(env_id in gym.registry for env_id in MINATAR_IDS)


@needs_minatar
def test_the_ids_are_minatars_own_registration(
    unregistered: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    import gymnasium.envs.registration as registration
    import minatar.gym

    theirs: dict[str, Any] = {}
    monkeypatch.setattr(registration, "registry", theirs)
    minatar.gym.register_envs()
    monkeypatch.undo()
    for env_id in MINATAR_IDS:  # undo restored the deletions too
        if env_id in gym.registry:
            monkeypatch.delitem(gym.registry, env_id)
    register_on_demand("MinAtar/Seaquest-v1")
    assert sorted(theirs) == sorted(MINATAR_IDS)
    for env_id, spec in theirs.items():
        ours = gym.spec(env_id)
        assert (ours.entry_point, ours.kwargs) == (spec.entry_point, spec.kwargs)
        assert ours.max_episode_steps is None  # as MinAtar's dqn.py: no time limit


@needs_minatar
def test_a_users_registration_is_kept(unregistered: None) -> None:
    gym.register("MinAtar/Breakout-v0", entry_point="minatar.gym:BaseEnv", kwargs={"game": "x"})
    register_on_demand("MinAtar/Freeway-v0")
    assert gym.spec("MinAtar/Breakout-v0").kwargs == {"game": "x"}
    assert gym.spec("MinAtar/Freeway-v0").kwargs["game"] == "freeway"


@needs_minatar
def test_the_cli_and_make_agent_find_the_ids(unregistered: None) -> None:
    assert resolve_env_id("MinAtar/Breakout-v0") == "MinAtar/Breakout-v0"
    for env_id in MINATAR_IDS:
        gym.registry.pop(env_id, None)
    agent = geql.make_agent("MinAtar/Asterix-v1", "booster", "uniform", seed=0)
    assert agent.env.action_space.n == 5  # Asterix's minimal action set


# -- featurizers -----------------------------------------------------------------------------


@needs_minatar
@pytest.mark.parametrize("game", sorted(GAMES))
def test_the_flat_featurizer_is_the_spaces_flattening_on_real_frames(game: str) -> None:
    seen = frames(f"MinAtar/{game}-v0", 60)
    space = gym.make(f"MinAtar/{game}-v0").observation_space
    flat, default = flat_featurizer(space), default_featurizer(space)
    assert flat.n_features == default.n_features == 100 * space.shape[2]
    for obs in seen:
        x = flat(obs)
        assert x.dtype == np.float64 and set(np.unique(x)) <= {0.0, 1.0}
        np.testing.assert_array_equal(x, default(obs))
        row, col, channel = np.argwhere(obs)[0]
        assert x[(row * 10 + col) * space.shape[2] + channel] == 1.0


def reference_coords(obs: np.ndarray) -> np.ndarray:
    """coords_featurizer written out one channel at a time."""
    channels = obs.shape[2]
    features: list[float] = []
    for c in range(channels):
        rows, cols = np.nonzero(obs[:, :, c])
        if len(rows) == 0:
            features += [0.0] + [-1.0] * 6
        else:
            features += [len(rows), rows.min(), rows.max(), rows.mean()]
            features += [cols.min(), cols.max(), cols.mean()]
    player_rows, player_cols = np.nonzero(obs[:, :, 0])
    for c in range(1, channels):
        rows, cols = np.nonzero(obs[:, :, c])
        if len(player_rows) == 0 or len(rows) == 0:
            features += [10.0, 10.0]
            continue
        row, col = round(player_rows.mean()), round(player_cols.mean())
        k = np.argmin(np.abs(rows - row) + np.abs(cols - col))
        features += [rows[k] - row, cols[k] - col]
    return np.array(features, dtype=np.float64)


@needs_minatar
@pytest.mark.parametrize("game", sorted(GAMES))
def test_the_coords_featurizer_on_real_frames(game: str) -> None:
    seen = frames(f"MinAtar/{game}-v0", 300, seed=1)
    featurizer = coords_featurizer(gym.make(f"MinAtar/{game}-v0").observation_space)
    channels = seen[0].shape[2]
    assert featurizer.n_features == len(coords_names(channels)) == 7 * channels + 2 * channels - 2
    outputs = [featurizer(obs) for obs in seen]
    for obs, x in zip(seen, outputs, strict=True):
        np.testing.assert_array_equal(x, reference_coords(obs))
    assert len({x.tobytes() for x in outputs}) > 10  # the frames move, and so do the features


def test_the_coords_featurizer_by_hand() -> None:
    obs = np.zeros((10, 10, 3), dtype=bool)
    obs[9, 4, 0] = True  # the player
    obs[2, 1, 1] = obs[6, 7, 1] = True  # two objects: the second is nearer the player
    featurizer = coords_featurizer(gym.spaces.Box(0, 1, (10, 10, 3), bool))
    x = dict(zip(coords_names(3), featurizer(obs), strict=True))
    assert (x["c1_count"], x["c1_row_min"], x["c1_row_max"], x["c1_col_mean"]) == (2, 2, 6, 4)
    assert (x["c1_row_from_player"], x["c1_col_from_player"]) == (-3, 3)
    assert (x["c2_count"], x["c2_row_mean"], x["c2_row_from_player"]) == (0, -1, 10)


def test_the_minatar_featurizers_refuse_other_spaces() -> None:
    env = gym.make("CartPole-v1")
    for name in ("minatar-flat", "minatar-coords"):
        with pytest.raises(EnvironmentMismatchError, match="10 x 10 x C"):
            geql.make_agent(env, "booster", "uniform", featurizer=name)


# -- runs, model files, safety ---------------------------------------------------------------


def tiny_spec(featurizer: str | None = None) -> Any:
    return spec_from_dict(
        {
            "name": "minatar-tiny",
            "title": "MinAtar, tiny",
            "env_id": "MinAtar/Breakout-v0",
            **({"featurizer": featurizer} if featurizer else {}),
            "seed": 3,
            "last_k": 2,
            "scales": {"quick": {"trials": 1, "episodes": 8}},
            "configs": [
                {"name": "booster-uniform", "approximator": "booster", "exploration": "uniform"}
            ],
        }
    )


@needs_minatar
def test_a_tiny_trial_job_runs_in_process(unregistered: None) -> None:
    (job,) = make_plan(tiny_spec("minatar-coords"), "quick").jobs()
    assert job.env_spec.entry_point == "minatar.gym:BaseEnv"
    columns = run_trial(job)
    assert len(columns["return"]) == 8 and np.isfinite(columns["return"]).all()


@needs_minatar
@pytest.mark.slow
def test_a_tiny_run_through_the_experiments_machinery(unregistered: None, tmp_path: Path) -> None:
    spec = tiny_spec("minatar-coords")
    plan = make_plan(spec, "quick")
    backend = LocalBackend(workers=1)
    try:
        summary = run_experiment(plan, tmp_path / "run", backend, progress=False)
    finally:
        backend.close()
    assert summary.completed == 1 and not summary.failed
    returns = ResultStore(tmp_path / "run").read_trial("booster-uniform", 0, 8, spec.spec_hash(8))[
        "return"
    ]
    assert len(returns) == 8 and np.isfinite(returns).all()


@pytest.fixture
def saved(tmp_path: Path) -> Path:
    register_on_demand("MinAtar/Breakout-v0")
    agent = geql.make_agent("MinAtar/Breakout-v0", "booster", "uniform", seed=1)
    agent.learn(total_timesteps=300)
    agent.save(tmp_path / "breakout.npz")
    return tmp_path / "breakout.npz"


@needs_minatar
def test_a_model_round_trips_in_a_process_that_never_registered_minatar(
    saved: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    original = geql.load(saved)
    expected = [
        original.predict(obs, deterministic=True)[0] for obs in frames("MinAtar/Breakout-v0", 40)
    ]
    for env_id in MINATAR_IDS:
        monkeypatch.delitem(gym.registry, env_id)
    loaded = geql.load(saved)
    assert loaded.env.spec.id == "MinAtar/Breakout-v0"
    got = [loaded.predict(obs, deterministic=True)[0] for obs in frames("MinAtar/Breakout-v0", 40)]
    assert got == expected


@needs_minatar
@pytest.mark.parametrize(
    "entry_point", ["minatar.environment:Environment", "os:system", "minatar.gym:BaseEnvX"]
)
def test_a_stored_minatar_spec_naming_other_code_is_refused(
    saved: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, entry_point: str
) -> None:
    with np.load(saved, allow_pickle=False) as data:
        arrays = {key: data[key] for key in data.files}
    meta = json.loads(str(arrays["meta"]))
    spec = json.loads(meta["env"]["spec"])
    assert spec["entry_point"] == "minatar.gym:BaseEnv"
    spec["entry_point"] = entry_point
    meta["env"]["spec"] = json.dumps(spec)
    evil = tmp_path / "evil.npz"
    np.savez(evil, **(arrays | {"meta": np.array(json.dumps(meta))}))
    for env_id in MINATAR_IDS:  # registered from geql's table on load, never from the file
        monkeypatch.delitem(gym.registry, env_id)
    with pytest.raises(UnsafeFileError, match="entry_point"):
        geql.load(evil)
    assert gym.spec("MinAtar/Breakout-v0").entry_point == "minatar.gym:BaseEnv"


@needs_minatar
def test_geqls_default_on_minatar_is_the_coords_featurizer_and_old_flat_files_still_load(
    tmp_path: Path,
) -> None:
    register_on_demand("MinAtar/Breakout-v0")
    agent = geql.make_agent("MinAtar/Breakout-v0", "booster", "uniform", seed=1)
    assert agent.featurizer.name == "minatar-coords" and agent.featurizer.n_features == 34
    flat = geql.make_agent("MinAtar/Breakout-v0", "booster", "uniform", featurizer="minatar-flat")
    assert flat.featurizer.n_features == 400
    # A model file from before: the default then was the space's flattening ("flatten").
    space = gym.make("MinAtar/Breakout-v0").observation_space
    old = geql.make_agent(
        "MinAtar/Breakout-v0", "booster", "uniform", seed=2, featurizer=default_featurizer(space)
    )
    old.learn(total_timesteps=300)
    assert old.featurizer.name == "flatten"
    old.save(tmp_path / "old.npz")
    loaded = geql.load(tmp_path / "old.npz")
    assert loaded.featurizer.name == "flatten" and loaded.featurizer.n_features == 400
    seen = frames("MinAtar/Breakout-v0", 30)
    assert [loaded.predict(o)[0] for o in seen] == [old.predict(o)[0] for o in seen]
