"""Fuzzing the spec loader from the shipped specs: every mutant loads or is one ConfigError.

Mutations of the parsed data (a key dropped, an unknown key added, a value replaced by one of
another type, a list entry duplicated) go through ``spec_from_dict``, the path a results
manifest takes; edits of the TOML text (characters replaced, inserted, deleted, lines
duplicated) go through ``load_spec``. Neither may raise anything but a GeqlError, and loading
may write nothing. Issue 33.
"""

from __future__ import annotations

import contextlib
import datetime
import math
import os
import tempfile
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from geql.errors import GeqlError
from geql.experiments.specs import ExperimentSpec, load_spec, spec_from_dict

SPECS = sorted((Path(__file__).parent / "../src/geql/experiments/specs").glob("*.toml"))
TEXTS = {path.stem: path.read_text(encoding="utf-8") for path in SPECS}


def _nested(depth: int, inner: Any) -> Any:
    for _ in range(depth):
        inner = [inner]
    return inner


SCALARS = st.one_of(
    st.text(max_size=20),
    st.sampled_from(["", "false", "true", "0", "nan", "geql/NChain-v0", "os:system", "rmax"]),
    st.integers(),
    st.integers(min_value=2**63 - 2, max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf, -0.0, 1e308]),
    st.booleans(),
    st.just("x" * 100_000),
    st.just(datetime.date(2016, 5, 1)),
    st.none(),
)
VALUES = st.one_of(
    SCALARS,
    st.recursive(
        SCALARS,
        lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner),
        max_leaves=6,
    ),
    st.integers(1, 1200).map(lambda depth: _nested(depth, 1)),
    st.integers(1, 60).map(lambda depth: _nested(depth, {"a": 1})),
)


def _paths(node: Any, path: tuple = ()) -> Iterator[tuple]:
    """Every place in a parsed spec: a key of a table or an index of an array."""
    yield path
    if isinstance(node, dict):
        for key, child in node.items():
            yield from _paths(child, (*path, key))
    elif isinstance(node, list):
        for index, child in enumerate(node):
            yield from _paths(child, (*path, index))


def _at(data: Any, path: tuple) -> Any:
    for part in path:
        data = data[part]
    return data


@st.composite
def mutated_data(draw: st.DrawFn) -> dict[str, Any]:
    data = tomllib.loads(TEXTS[draw(st.sampled_from(sorted(TEXTS)))])
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _paths(data) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent, last = _at(data, path[:-1]), path[-1]
        action = draw(st.sampled_from(["drop", "add", "replace", "replace", "duplicate"]))
        if action == "drop":
            del parent[last]
        elif action == "add":
            target = parent[last] if isinstance(parent[last], dict | list) else parent
            if isinstance(target, dict):
                target[draw(st.sampled_from(["bogus", "name", "band", "id", "x"]))] = draw(VALUES)
            else:
                target.append(draw(VALUES))
        elif action == "replace":
            parent[last] = draw(VALUES)
        elif isinstance(parent, list):
            parent.append(parent[last])  # the same entry twice (a config, a claim, a pair)
        else:
            parent[last] = [parent[last], parent[last]]
    return data


@st.composite
def mutated_text(draw: st.DrawFn) -> str:
    text = TEXTS[draw(st.sampled_from(sorted(TEXTS)))]
    for _ in range(draw(st.integers(1, 4))):
        at = draw(st.integers(0, len(text)))
        action = draw(st.sampled_from(["replace", "insert", "delete", "duplicate line", "bom"]))
        if action == "bom":
            text = "\ufeff" + text
        elif action == "duplicate line":
            lines = text.splitlines(keepends=True)
            index = draw(st.integers(0, max(len(lines) - 1, 0)))
            text = "".join(lines[: index + 1] + lines[index:])
        else:
            piece = draw(
                st.text(max_size=4) | st.sampled_from(["[", "]", '"', "=", "\n", "{", "}", "#"])
            )
            end = at + (draw(st.integers(1, 8)) if action != "insert" else 0)
            text = text[:at] + (piece if action != "delete" else "") + text[end:]
    return text


@contextlib.contextmanager
def _empty_cwd() -> Iterator[Path]:
    """Run in an empty folder, and check that loading left it empty."""
    old = Path.cwd()
    with tempfile.TemporaryDirectory() as folder:
        os.chdir(folder)
        try:
            yield Path(folder)
            assert not list(Path(folder).iterdir()), "loading a spec wrote a file"
        finally:
            os.chdir(old)


def _loads_or_refuses(load: Any, argument: Any) -> None:
    try:
        spec = load(argument)
    except GeqlError as error:
        message = str(error)
        assert message and "\n" not in message, message
    else:
        assert isinstance(spec, ExperimentSpec)


def _check_data(data: dict[str, Any]) -> None:
    with _empty_cwd():
        _loads_or_refuses(spec_from_dict, data)


def _check_text(text: str) -> None:
    with _empty_cwd() as folder:
        path = folder / "mutant.toml"
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        _loads_or_refuses(load_spec, path)
        path.unlink()


FAST = settings(
    max_examples=40,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
SLOW = settings(FAST, max_examples=400, derandomize=False)


@FAST
@given(data=mutated_data(), text=mutated_text())
def test_mutated_shipped_specs_load_or_are_one_config_error(data, text) -> None:
    _check_data(data)
    _check_text(text)


@pytest.mark.slow
@SLOW
@given(data=mutated_data(), text=mutated_text())
def test_mutated_shipped_specs_load_or_are_one_config_error_at_length(data, text) -> None:
    _check_data(data)
    _check_text(text)
