"""Fuzzing saved models: every mutant loads to a working agent or is refused with a geql error.

Mutations of the stored env spec, the metadata (config, counts, env identity), the arrays and
the raw bytes, with code-naming values mixed in (``os:system``, a module that leaves a marker
when imported). Never another exception, never a side effect. The fast lane runs a fixed,
small number of examples; the slow lane many more.
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import geql
from geql.errors import GeqlError

MARKER_MODULE = "geql_fuzz_marker"
DANGEROUS = [
    "os:system",
    "subprocess:call",
    "builtins:exec",
    f"{MARKER_MODULE}:run",
    f"{MARKER_MODULE}:Env-v0",
    "gymnasium.wrappers:TransformObservation",
    "geql.agents.history:StepInfoRecorder",
    "CartPole-v1",
    "geql/NChain-v0",
]
SPEC_FIELDS = [
    "id",
    "entry_point",
    "vector_entry_point",
    "kwargs",
    "max_episode_steps",
    "additional_wrappers",
    "order_enforce",
    "disable_env_checker",
    "reward_threshold",
    "nondeterministic",
]
DELETE = object()

leaves = (
    st.none()
    | st.booleans()
    | st.integers(-(2**70), 2**70)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=12)
    | st.sampled_from(DANGEROUS)
)
json_values = st.recursive(
    leaves,
    lambda inner: (
        st.lists(inner, max_size=3)
        | st.dictionaries(st.sampled_from(["command", "n", "name", "entry_point", "kwargs"]), inner)
        | st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=8,
)
wrapper_lists = st.lists(
    st.fixed_dictionaries(
        {
            "name": st.text(max_size=6),
            "entry_point": st.sampled_from(DANGEROUS) | st.text(max_size=12),
            "kwargs": st.none() | st.dictionaries(st.sampled_from(["command", "f"]), json_values),
        }
    ),
    max_size=2,
)
new_values = json_values | wrapper_lists | st.just(DELETE)


@pytest.fixture(scope="module")
def base_models(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    folder = tmp_path_factory.mktemp("fuzz-base")
    made = []
    for env, method, exploration, extra in (
        (gym.make("CartPole-v1"), "booster", "iauu", {}),
        (gym.make("geql/NChain-v0", n=7), "tabular", "uniform", {}),
        (gym.make("CartPole-v1", max_episode_steps=50), "linear", "uniform", {}),
        (gym.make("geql/Blackjack-v0"), "rmax", None, {"rmax_rmax": 1.0}),
    ):
        agent = geql.make_agent(env, method, exploration, seed=0, **extra)
        agent.learn(episodes=3)
        made.append(folder / f"{method}.npz")
        agent.save(made[-1])
    return made


@pytest.fixture(scope="module")
def sandbox(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A cwd and an importable module: both show whether anything a file named was run."""
    folder = tmp_path_factory.mktemp("fuzz-sandbox")
    marker = folder / "RAN"
    (folder / f"{MARKER_MODULE}.py").write_text(
        f"from pathlib import Path\nPath({str(marker)!r}).touch()\n"
        f"def run(*args, **kwargs):\n    Path({str(marker)!r}).touch()\n"
    )
    sys.path.insert(0, str(folder))
    cwd = os.getcwd()
    os.chdir(folder)
    yield folder
    os.chdir(cwd)
    sys.path.remove(str(folder))


def _read(path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    with np.load(path, allow_pickle=False) as data:
        arrays = {key: data[key] for key in data.files}
    return json.loads(str(arrays.pop("meta"))), arrays


def _set(table: dict[str, Any], key: str, value: Any) -> None:
    if value is DELETE:
        table.pop(key, None)
    else:
        table[key] = value


def _check(path: Path, sandbox: Path, before: set[str]) -> None:
    """Load ``path``: a geql error, or an agent whose greedy action is a valid action."""
    try:
        agent = geql.load(path)
    except GeqlError:
        pass
    else:
        space = agent.env.observation_space
        space.seed(0)
        action, state = agent.predict(space.sample())
        assert 0 <= action < agent.env.action_space.n and state is None
    assert MARKER_MODULE not in sys.modules
    assert set(os.listdir(sandbox)) == before, "loading a model file left a file behind"


def _mutants() -> st.SearchStrategy[Callable[[dict[str, Any], dict[str, np.ndarray]], Any]]:
    """Edits of one model's (metadata, arrays): each a function that applies itself."""

    def spec_edit(edits: list[tuple[str, Any]]) -> Callable[..., None]:
        def apply(meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
            try:
                spec = json.loads(meta["env"]["spec"])
            except (TypeError, ValueError, KeyError, IndexError):  # an earlier edit replaced it
                return
            if not isinstance(spec, dict):
                return
            for key, value in edits:
                _set(spec, key, value)
            meta["env"]["spec"] = json.dumps(spec)
            if isinstance(spec.get("id"), str):
                meta["env"]["id"] = spec["id"]

        return apply

    def spec_text(text: str) -> Callable[..., None]:
        def apply(meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
            if isinstance(meta.get("env"), dict):
                meta["env"]["spec"] = text

        return apply

    def meta_edit(where: str, key: str, value: Any) -> Callable[..., None]:
        def apply(meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
            table = meta if where == "top" else meta.get(where)
            if isinstance(table, dict):
                keys = sorted(table)
                _set(table, keys[0] if keys and key == "" else key, value)  # "": its first key

        return apply

    def array_edit(pick: int, action: str, replacement: np.ndarray) -> Callable[..., None]:
        def apply(meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
            if not arrays:  # an earlier edit deleted them all
                return
            key = sorted(arrays)[pick % len(arrays)]
            if action == "delete":
                del arrays[key]
            elif action == "replace":
                arrays[key] = replacement
            elif action == "flatten":
                arrays[key] = arrays[key].reshape(-1)
            elif action == "truncate":
                arrays[key] = arrays[key].reshape(-1)[: max(0, arrays[key].size - 1)]
            elif action == "float":
                arrays[key] = np.full(arrays[key].shape, np.nan)

        return apply

    spec_fields = st.sampled_from(SPEC_FIELDS) | st.text(max_size=6)
    config_keys = st.sampled_from(
        ["approximator", "exploration", "preset", "seed_entropy", "gamma", "max_depth"]
    ) | st.just("")
    small_arrays = hnp.arrays(
        st.sampled_from([np.float64, np.float32, np.int64, np.int8, np.uint8, np.bool_, "U4"]),
        hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4),
    )
    return st.one_of(
        st.lists(st.tuples(spec_fields, new_values), min_size=1, max_size=3).map(spec_edit),
        (st.text(max_size=30) | json_values.map(json.dumps)).map(spec_text),
        st.builds(
            meta_edit,
            st.sampled_from(["top", "config", "env"]),
            config_keys
            | st.sampled_from(["format_version", "n_features", "episodes_done", "env", "config"])
            | st.sampled_from(["id", "spec", "observation_space", "action_space"]),
            new_values,
        ),
        st.builds(
            array_edit,
            st.integers(0, 1000),
            st.sampled_from(["delete", "replace", "flatten", "truncate", "float"]),
            small_arrays,
        ),
    )


def _fuzz_once(
    base_models: list[Path], sandbox: Path, which: int, edits: list[Any], cut: int | None
) -> None:
    before = set(os.listdir(sandbox))
    meta, arrays = _read(base_models[which % len(base_models)])
    for edit in edits:
        edit(meta, arrays)
    path = sandbox / "mutant.npz.tmp"
    with open(path, "wb") as handle:
        np.savez(handle, **(arrays | {"meta": np.array(json.dumps(meta))}))
    if cut is not None:  # a truncated download or a flipped byte
        data = bytearray(path.read_bytes())
        position = cut % len(data)
        data[position] ^= 0x5A
        path.write_bytes(bytes(data[: len(data) - cut % 7]))
    before.add(path.name)
    _check(path, sandbox, before)
    path.unlink()


FUZZ = dict(
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


@pytest.mark.filterwarnings("error::RuntimeWarning")  # a silent cast of nonsense is a failure
@settings(max_examples=60, derandomize=True, **FUZZ)
@given(
    which=st.integers(0, 3),
    edits=st.lists(_mutants(), min_size=1, max_size=3),
    cut=st.none() | st.integers(0, 10**6),
)
def test_fuzzed_model_files_load_or_are_refused(
    base_models: list[Path], sandbox: Path, which: int, edits: list[Any], cut: int | None
) -> None:
    _fuzz_once(base_models, sandbox, which, edits, cut)


@pytest.mark.slow
@pytest.mark.filterwarnings("error::RuntimeWarning")
@settings(max_examples=1500, **FUZZ)
@given(
    which=st.integers(0, 3),
    edits=st.lists(_mutants(), min_size=1, max_size=4),
    cut=st.none() | st.integers(0, 10**6),
)
def test_fuzzed_model_files_many(
    base_models: list[Path], sandbox: Path, which: int, edits: list[Any], cut: int | None
) -> None:
    _fuzz_once(base_models, sandbox, which, edits, cut)
