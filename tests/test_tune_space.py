"""geql tune's search space: from the declarations, narrowed by a space file, refused early."""

from __future__ import annotations

import dataclasses

import pytest

import geql
from geql import registry
from geql.cli import main
from geql.config import Interval
from geql.errors import ConfigError
from geql.tuning import build_space, check_seeds

pytest.importorskip("optuna")


def _dims(space):
    return {d.name: d for d in space.dimensions}


def test_the_default_space_follows_the_declarations() -> None:
    space = build_space("booster", "uniform", "geql")
    dims = _dims(space)
    assert dims["alpha0"].searched and dims["alpha0"].log and dims["alpha0"].source == "declared"
    assert (dims["max_depth"].low, dims["max_depth"].high, dims["max_depth"].kind) == (1, 6, "int")
    assert dims["action_encoding"].choices == ("per_action", "shared", "feature")
    assert dims["double_q"].choices == (False, True)
    # No hint: fixed at the preset's value, not the declaration's default.
    assert not dims["max_trees"].searched and dims["max_trees"].value == 20_000
    assert not dims["persistent_advantage"].searched  # declared search=False
    assert space.base_sample() is not None  # the preset lies inside the default space
    assert space.overrides({"alpha0": 0.3}) == {"alpha0": 0.3}


def test_sb3_spaces_are_restricted_to_what_the_agents_declare() -> None:
    dqn = _dims(build_space("sb3-dqn", "uniform", "geql"))
    assert dqn["dqn_learning_rate"].log and (
        dqn["dqn_learning_rate"].low,
        dqn["dqn_learning_rate"].high,
    ) == (1e-5, 1e-2)
    assert not dqn["policy_input"].searched and not dqn["threads"].searched
    ppo = _dims(build_space("sb3-ppo", None, "geql"))
    assert ppo["n_steps"].searched and "dqn_learning_rate" not in ppo


def test_every_declared_hint_lies_inside_its_valid_interval() -> None:
    for kind in ("agent", "approximator", "explorer"):
        for name in registry.names(kind):
            cls = registry.get(kind, name).params_class()
            for field in dataclasses.fields(cls) if cls is not None else ():
                hint, meta = field.metadata.get("search"), field.metadata
                if isinstance(hint, tuple):
                    interval: Interval = meta["interval"]
                    assert hint[0] < hint[1], field.name
                    assert interval.contains(hint[0]) and interval.contains(hint[1]), field.name
                    assert not meta["log"] or hint[0] > 0, field.name
                    if meta["kind"] is int:
                        assert all(isinstance(v, int) for v in hint), field.name


def test_a_space_file_narrows_fixes_and_offers_choices() -> None:
    entries = {
        "approximator": {
            "alpha0": {"low": 0.05, "high": 0.3, "log": True},
            "max_depth": {"choices": [2, 3]},
            "action_encoding": "shared",
            "n_step": {"low": 1, "high": 3},  # no hint: searched because the file asks
        },
        "exploration": {"epsilon_min": 0.02},
    }
    dims = _dims(build_space("booster", "uniform", "geql", entries))
    assert (dims["alpha0"].low, dims["alpha0"].high) == (0.05, 0.3)
    assert dims["max_depth"].choices == (2, 3)
    assert not dims["action_encoding"].searched and dims["action_encoding"].value == "shared"
    assert dims["n_step"].searched and dims["epsilon_min"].value == 0.02


BAD_SPACES = {
    "unknown name": ("[approximator]\nmax_dept = 3\n", "has no parameter 'max_dept'"),
    "unknown section": ("[optimizer]\nalpha0 = 0.1\n", "unknown section"),
    "out of range": ("[approximator]\nalpha0 = {low = 0.1, high = 2.0}\n", "must be in"),
    "low above high": ("[approximator]\nmax_depth = {low = 5, high = 3}\n", "must be below"),
    "low equals high": ("[approximator]\nalpha0 = {low = 0.1, high = 0.1}\n", "must be below"),
    "wrong kind": ("[approximator]\nmax_depth = {low = 1.5, high = 3}\n", "integer"),
    "range on options": (
        "[approximator]\naction_encoding = {low = 1, high = 2}\n",
        "no range",
    ),
    "bad choice": ('[approximator]\naction_encoding = {choices = ["tree"]}\n', "one of"),
    "log from zero": (
        "[approximator]\nl2_regularization = {low = 0, high = 5, log = true}\n",
        "log",
    ),
    "unknown key": ("[approximator]\nalpha0 = {low = 0.1, hi = 0.2}\n", "unknown key"),
    "fixed clash": ("[approximator]\ntarget_every = 0\ndouble_q = true\n", "double_q"),
    "not toml": ("[approximator\n", "not valid TOML"),
    "no explorer section for sb3": ("[exploration]\nepsilon0 = 0.2\n", "no [exploration]"),
}


@pytest.mark.parametrize("case", sorted(BAD_SPACES))
def test_a_bad_space_file_is_one_line_exit_2_before_any_trial(case, tmp_path, capsys) -> None:
    text, message = BAD_SPACES[case]
    path = tmp_path / "space.toml"
    path.write_text(text)
    out = tmp_path / "run"
    approximator = "sb3-dqn" if "sb3" in case else "booster"
    code = main(
        [
            "tune",
            "CartPole-v1",
            "-a",
            approximator,
            "--space",
            str(path),
            "--out",
            str(out),
            "--trials",
            "1",
            "--budget",
            "10",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and message in err, err
    assert not out.exists()  # no folder, no study, no task


def test_tuning_and_evaluation_seeds_are_disjoint() -> None:
    tuning, held_out = check_seeds(5, None, 10)
    assert tuning == [1000, 1001, 1002, 1003, 1004] and held_out == list(range(10))
    assert not set(tuning) & set(held_out)
    with pytest.raises(ConfigError, match=r"overlap on \[1000, 1001, 1002\]"):
        check_seeds(3, None, 2000)  # 2000 held-out seeds reach the tuning ones
    with pytest.raises(ConfigError, match="overlap"):
        check_seeds(1, [5, 6], [6, 7])
    with pytest.raises(ConfigError, match="repeat"):
        check_seeds(1, [5, 5], 3)


def test_overlapping_seeds_given_on_the_command_line_are_refused(tmp_path, capsys) -> None:
    out = tmp_path / "run"
    argv = ["tune", "CartPole-v1", "--tune-seeds", "3,4", "--eval-seeds", "5", "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "overlap on [3, 4]" in err
    assert not out.exists()


def test_load_params_refuses_a_bad_file_in_one_line(tmp_path) -> None:
    path = tmp_path / "best.toml"
    path.write_text('approximator = "booster"\n[params]\nmax_depth = 0\n')
    with pytest.raises(ConfigError, match="max_depth must be in") as caught:
        geql.load_params(path)
    assert "\n" not in str(caught.value)
    path.write_text('approximator = "booster"\nlearning = 1\n')
    with pytest.raises(ConfigError, match="unknown key"):
        geql.load_params(path)
    path.write_text('preset = "paper"\napproximator = "sb3-dqn"\n[params]\nhidden = 32\n')
    assert geql.load_params(path) == {
        "approximator": "sb3-dqn",
        "exploration": None,
        "preset": "paper",
        "hidden": 32,
    }
