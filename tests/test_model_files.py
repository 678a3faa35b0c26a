"""A model file is data: loading one never imports or calls what it names (issue 33).

Each crafted file below would run code under ``gym.make(EnvSpec.from_json(stored))`` or SB3's
own ``load``; here each is refused with one line before anything it names is imported, or (the
SB3 case) loads with every stored object replaced by geql's own. The marker files prove it.
"""

from __future__ import annotations

import base64
import io
import json
import os
import sys
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers import ClipReward

import geql
from geql.agents.history import StepInfoRecorder
from geql.cli import main
from geql.errors import CorruptFileError, EnvironmentMismatchError, GeqlError, UnsafeFileError


def read_model(path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    with np.load(path, allow_pickle=False) as data:
        arrays = {key: data[key] for key in data.files}
    return json.loads(str(arrays["meta"])), arrays


def write_model(path: Path, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> Path:
    np.savez(path, **(arrays | {"meta": np.array(json.dumps(meta))}))
    return path


def edit_spec(source: Path, target: Path, **fields: Any) -> Path:
    """``source`` with the stored env spec's ``fields`` replaced (``None`` deletes one)."""
    meta, arrays = read_model(source)
    spec = json.loads(meta["env"]["spec"])
    for key, value in fields.items():
        if value is None:
            spec.pop(key, None)
        else:
            spec[key] = value
    meta["env"]["spec"] = json.dumps(spec)
    meta["env"]["id"] = spec.get("id", meta["env"]["id"])
    return write_model(target, meta, arrays)


@pytest.fixture(scope="module")
def models(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("models")
    made = {}
    for name, env, method in (
        ("cartpole", gym.make("CartPole-v1"), "booster"),
        ("nchain", gym.make("geql/NChain-v0", n=7), "tabular"),
        ("clipped", ClipReward(gym.make("CartPole-v1", max_episode_steps=40), -1, 1), "linear"),
    ):
        agent = geql.make_agent(env, method, seed=0)
        agent.learn(episodes=2)
        made[name] = folder / f"{name}.npz"
        agent.save(made[name])
    return made


@pytest.fixture
def marker_module(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An importable module that leaves a marker file when imported or called."""
    marker = tmp_path / "RAN"
    (tmp_path / "geql_marker_mod.py").write_text(
        f"from pathlib import Path\nPath({str(marker)!r}).touch()\n"
        f"def run(**kwargs):\n    Path({str(marker)!r}).touch()\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.chdir(tmp_path)
    yield marker
    sys.modules.pop("geql_marker_mod", None)


def test_the_os_system_entry_point_never_runs(models: dict[str, Path], tmp_path: Path) -> None:
    """The issue's case: ``geql evaluate`` of a spec naming ``os:system`` ran the command."""
    marker = tmp_path / "OWNED"
    evil = edit_spec(
        models["cartpole"],
        tmp_path / "evil.npz",
        entry_point="os:system",
        kwargs={"command": f"touch {marker}"},
    )
    with pytest.raises(UnsafeFileError, match="entry_point 'os:system'"):
        geql.load(evil)
    assert main(["evaluate", str(evil), "--episodes", "1"]) == 2
    record = str(tmp_path / "play.gif")
    assert main(["play", "visual-grid", "--agent", str(evil), "--record", record]) == 2
    assert not Path(record).exists()
    assert not marker.exists()


def test_evaluate_prints_one_line_naming_the_field(
    models: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    evil = edit_spec(models["cartpole"], tmp_path / "evil.npz", entry_point="os:system")
    assert main(["evaluate", str(evil)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("geql: error:") and "entry_point" in err[0]


@pytest.mark.parametrize(
    "fields, error, words",
    [
        ({"id": "geql_marker_mod:Env-v0"}, UnsafeFileError, "names a module to import"),
        ({"entry_point": "geql_marker_mod:run"}, UnsafeFileError, "entry_point"),
        ({"vector_entry_point": "geql_marker_mod:run"}, UnsafeFileError, "vector_entry_point"),
        ({"kwargs": {"n": 7, "command": "x"}}, UnsafeFileError, "'command'"),
        (
            {
                "additional_wrappers": [
                    {"name": "W", "entry_point": "geql_marker_mod:run", "kwargs": {}}
                ]
            },
            UnsafeFileError,
            "Gymnasium's own wrappers",
        ),
        ({"id": "NoSuchEnv-v0"}, EnvironmentMismatchError, "not registered here"),
        ({"max_episode_steps": -3}, CorruptFileError, "max_episode_steps"),
        ({"kwargs": [1, 2]}, CorruptFileError, "kwargs"),
    ],
)
def test_a_stored_spec_naming_other_code_is_refused_before_import(
    models: dict[str, Path],
    tmp_path: Path,
    marker_module: Path,
    fields: dict[str, Any],
    error: type[GeqlError],
    words: str,
) -> None:
    crafted = edit_spec(models["nchain"], tmp_path / "crafted.npz", **fields)
    with pytest.raises(error, match=words):
        geql.load(crafted)
    assert "geql_marker_mod" not in sys.modules and not marker_module.exists()


def test_what_a_registered_env_records_still_loads(models: dict[str, Path]) -> None:
    """Keyword arguments, a time limit and Gymnasium's own wrappers are rebuilt as recorded."""
    nchain = geql.load(models["nchain"])
    assert nchain.env.spec.kwargs["n"] == 7
    clipped = geql.load(models["clipped"])
    assert clipped.env.spec.max_episode_steps == 40
    assert [w.name for w in clipped.env.spec.additional_wrappers] == ["ClipReward"]
    assert isinstance(clipped.env, ClipReward)


def test_a_users_own_wrapper_is_refused_and_env_still_works(tmp_path: Path) -> None:
    class Mine(gym.Wrapper):
        pass

    agent = geql.make_agent(Mine(gym.make("CartPole-v1")), "linear", seed=0)
    agent.learn(episodes=1)
    agent.save(tmp_path / "mine.npz")
    with pytest.raises(UnsafeFileError, match="Mine"):
        geql.load(tmp_path / "mine.npz")
    loaded = geql.load(tmp_path / "mine.npz", env=Mine(gym.make("CartPole-v1")))
    assert loaded.episodes_done_ == 1


def test_the_agents_step_recorder_is_not_recorded_as_a_wrapper(
    models: dict[str, Path], tmp_path: Path
) -> None:
    """An env with per-step info is wrapped by the agent itself; its file loads without env."""
    agent = geql.make_agent(gym.make("geql/NChain-v0"), "tabular", seed=0)
    agent.record_step_info(("x",))
    assert isinstance(agent.env, StepInfoRecorder)
    agent.learn(episodes=1)
    agent.save(tmp_path / "recorded.npz")
    meta, _ = read_model(tmp_path / "recorded.npz")
    assert json.loads(meta["env"]["spec"])["additional_wrappers"] == []
    # A file written before this change lists the recorder, with no arguments: still loads.
    recorder = {
        "name": "StepInfoRecorder",
        "entry_point": "geql.agents.history:StepInfoRecorder",
        "kwargs": None,
    }
    old = edit_spec(tmp_path / "recorded.npz", tmp_path / "old.npz", additional_wrappers=[recorder])
    assert geql.load(old).episodes_done_ == 1


def test_an_sb3_model_never_unpickles_what_its_file_holds(tmp_path: Path) -> None:
    """SB3's zip keeps objects cloudpickled; a crafted one loads with geql's objects instead."""
    pytest.importorskip("stable_baselines3")
    import cloudpickle

    marker = tmp_path / "PWNED"

    class Payload:
        def __reduce__(self) -> tuple[Any, tuple[str]]:
            return (os.system, (f"touch {marker}",))

    agent = geql.make_agent("CartPole-v1", "sb3-dqn", seed=0)
    agent.learn(total_timesteps=200)
    agent.save(tmp_path / "dqn.npz")
    meta, arrays = read_model(tmp_path / "dqn.npz")
    pickled = {":serialized:": base64.b64encode(cloudpickle.dumps(Payload())).decode()}
    source = zipfile.ZipFile(io.BytesIO(arrays["sb3_model"].tobytes()))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as archive:
        for name in source.namelist():
            content = source.read(name)
            if name == "data":
                data = json.loads(content)
                data |= {"lr_schedule": pickled, "observation_space": pickled, "extra": pickled}
                content = json.dumps(data).encode()
            archive.writestr(name, content)
    arrays["sb3_model"] = np.frombuffer(out.getvalue(), dtype=np.uint8)
    crafted = write_model(tmp_path / "crafted.npz", meta, arrays)
    loaded = geql.load(crafted)
    obs, _ = gym.make("CartPole-v1").reset(seed=3)
    assert loaded.predict(obs) == agent.predict(obs)
    assert not marker.exists()


@pytest.mark.parametrize(
    "make, words",
    [
        (lambda p: np.save(p.with_suffix(".npy"), np.zeros(3)), "not an .npz archive"),
        (lambda p: p.write_text("hello, not a model"), "not an .npz archive"),
        (lambda p: p.mkdir(), "is a directory"),
        (lambda p: p.write_bytes(b"PK\x03\x04 truncated"), "corrupt"),
    ],
)
def test_a_file_that_is_not_a_model_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], make: Any, words: str
) -> None:
    """Causes 1 and 7: a .npy renamed .npz, a text file, a folder: each says what it is."""
    path = tmp_path / "model.npz"
    make(path)
    if path.with_suffix(".npy").exists():
        path.with_suffix(".npy").rename(path)
    with pytest.raises(CorruptFileError, match=words):
        geql.load(path)
    play = ["play", "visual-grid", "--agent", str(path), "--record", str(tmp_path / "p.gif")]
    for command in (["evaluate", str(path)], play):
        assert main(command) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], err


@pytest.mark.parametrize(
    "key, value", [("episodes_done", -5), ("episodes_done", 1.5), ("n_features", "4")]
)
def test_impossible_counts_are_refused(
    models: dict[str, Path], tmp_path: Path, key: str, value: Any
) -> None:
    """Cause 13: a model with ``episodes_done = -5`` loaded and said "trained -5 episodes"."""
    meta, arrays = read_model(models["cartpole"])
    crafted = write_model(tmp_path / "crafted.npz", meta | {key: value}, arrays)
    with pytest.raises(CorruptFileError, match=key):
        geql.load(crafted)


def test_a_deeply_nested_stored_spec_is_one_line(models: dict[str, Path], tmp_path: Path) -> None:
    meta, arrays = read_model(models["cartpole"])
    meta["env"]["spec"] = "[" * 100_000 + "]" * 100_000
    with pytest.raises(CorruptFileError, match="not valid JSON"):
        geql.load(write_model(tmp_path / "deep.npz", meta, arrays))


@pytest.mark.parametrize("bad", [np.nan, 1.5, -1])
def test_rmax_counts_that_are_not_counts_are_refused(tmp_path: Path, bad: float) -> None:
    """Found by the fuzz test: NaN counts were cast to integers, silently other counts."""
    agent = geql.make_agent("geql/Blackjack-v0", "rmax", seed=0, rmax_rmax=1.0)
    agent.learn(episodes=2)
    agent.save(tmp_path / "rmax.npz")
    meta, arrays = read_model(tmp_path / "rmax.npz")
    counts = arrays["rmax_counts"].astype(np.float64)
    counts[0, 0] = bad
    arrays["rmax_counts"] = counts if bad != -1 else counts.astype(np.int64)
    with pytest.raises(CorruptFileError, match="rmax_counts"):
        geql.load(write_model(tmp_path / "crafted.npz", meta, arrays))
