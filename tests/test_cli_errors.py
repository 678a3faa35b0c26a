"""Every class of bad input through the real CLI: exit 2, one line, no traceback, nothing lost.

Each case is checked before any work: the files already on disk stay byte-identical and no
results folder is left behind.
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest

from geql.cli import main

NCHAIN_SPEC = Path(__file__).parent / "../src/geql/experiments/specs/nchain.toml"


def _spec_with(tmp_path: Path, old: str, new: str) -> str:
    text = NCHAIN_SPEC.read_text()
    assert old in text
    path = tmp_path / "edited.toml"
    path.write_text(text.replace(old, new))
    return str(path)


def _digest(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


# An env whose package is missing, as LunarLander without Box2D.
if "geql-test/NeedsAPackage-v0" not in gym.registry:
    gym.register("geql-test/NeedsAPackage-v0", entry_point="no_such_package_xyz:Env")

CASES = {
    # environments
    "an env whose package is missing": (
        ["train", "geql-test/NeedsAPackage-v0", "-n", "1"],
        "cannot make environment 'geql-test/NeedsAPackage-v0'",
    ),
    "a misspelt env, with Gymnasium's hint": (["train", "CartPoel-v1"], "Did you mean"),
    "an env version that does not exist": (["train", "CartPole-v9"], "versioned environments"),
    # arguments and hyperparameters
    "two budgets": (["train", "nchain", "--steps", "10", "-n", "3"], "not allowed with"),
    "a budget of no steps": (["train", "nchain", "--steps", "0"], "--steps: must be >= 1"),
    "unknown env": (["train", "no-such-env"], "unknown environment"),
    "hyperparameter not taken": (["train", "blackjack", "--set", "max_dpth=3"], "max_dpth"),
    "NaN hyperparameter": (["train", "blackjack", "--set", "gamma=nan"], "gamma must be finite"),
    "infinite hyperparameter": (["train", "blackjack", "--set", "alpha0=inf"], "alpha0"),
    "wrong type": (["train", "blackjack", "--set", "max_depth=2.5"], "max_depth must be an int"),
    "out of range": (["train", "blackjack", "--set", "epsilon0=1.5"], "epsilon0 must be in"),
    "zero episodes": (["train", "blackjack", "-n", "0"], "must be >= 1"),
    "huge trials": (["run", "nchain", "--trials", "10000000000"], "at most 1,000,000"),
    "unknown spec": (["run", "no-such-spec"], "unknown spec"),
    "negative seed": (["train", "nchain", "-a", "tabular", "--seed", "-1"], "must be >= 0"),
    "negative world seed": (
        ["render", "hill-climbing", "--world-seed", "-3", "--out", "{tmp}/s.png"],
        "must be >= 0",
    ),
    "huge greedy evaluation": (["train", "nchain", "--eval", "1000000000000"], "at most"),
    "huge training run": (["train", "nchain", "-n", "1000000000000"], "at most"),
    "a make_agent argument in --set": (["train", "nchain", "--set", "preset=paper"], "--preset"),
    "absurd step size": (["train", "nchain", "--set", "alpha0=1e300"], "alpha0 must be in"),
    "absurd n-step": (["train", "nchain", "--set", "n_step=1000000000000"], "n_step must be in"),
    "NaN frame rate": (["play", "visual-grid", "--fps", "nan", "--record", "{tmp}/a.gif"], "fps"),
    "huge recording": (
        ["play", "visual-grid", "--episodes", "1000000000000", "--record", "{tmp}/a.gif"],
        "at most 100",
    ),
    "absurd worker count": (["run", "nchain", "--workers", "1000000"], "at most 1,024"),
    "no Ray cluster there": (
        ["run", "nchain", "--backend", "ray", "--ray-address", "127.0.0.1:1"],
        "no Ray cluster answers",
    ),
    # output paths
    "save into a directory": (["train", "nchain", "-n", "1", "--save", "{tmp}"], "directory"),
    "save into a missing folder": (
        ["train", "nchain", "-n", "1", "--save", "{tmp}/no/such/a.npz"],
        "does not exist",
    ),
    "unknown image extension": (["render", "visual-grid", "--out", "{tmp}/f.xyz"], "must end in"),
    "absurd image size": (
        ["render", "visual-grid", "--out", "{tmp}/f.png", "--width", "100000"],
        "--width must be between",
    ),
    "record into a missing folder": (
        ["play", "visual-grid", "--record", "{tmp}/no/a.gif"],
        "does not exist",
    ),
    "unknown record extension": (["play", "visual-grid", "--record", "{tmp}/a.avi"], ".gif"),
}


@pytest.mark.parametrize("args,message", list(CASES.values()), ids=list(CASES))
def test_bad_arguments_are_one_line_exit_2_and_touch_nothing(
    args, message, tmp_path, capsys
) -> None:
    keep = tmp_path / "keep.gif"
    keep.write_bytes(b"an old recording")
    before = _digest(tmp_path)
    argv = [a.replace("{tmp}", str(tmp_path)) for a in args]
    if argv[0] == "run":
        argv += ["--out", str(tmp_path / "results")]
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], err
    assert "Traceback" not in err
    assert _digest(tmp_path) == before
    assert not (tmp_path / "results").exists()


SPEC_CASES = {
    "agent option typo": ("[agent_kwargs]", "[agent_kwargs]\nrhoo = 0.5", "['rhoo']"),
    "bad env option": ("max_episode_steps = 50", "max_episode_steps = 50\nslip = 2.0", "slip"),
    "unknown env option": ("max_episode_steps = 50", "max_episode_steps = 50\nsize = 2", "size"),
    "unknown env id": ('"geql/NChain-v0"', '"geql/NoSuchEnv-v0"', "NoSuchEnv"),
    "unknown featurizer": ("last_k = 10", 'last_k = 10\nfeaturizer = "pixels"', "pixels"),
    "NaN in a spec": ("[agent_kwargs]", "[agent_kwargs]\ngamma = nan", "gamma must be finite"),
    "not TOML": ("[agent_kwargs]", "[agent_kwargs", "not valid TOML"),
    "a name that is a number": ('name = "nchain"', "name = 5", "name must be a str"),
    "a bad colour": ('color = "red"', 'color = "notacolor"', "not a colour"),
    "a bad line style": ('linestyle = "-"', 'linestyle = "~~~"', "linestyle"),
    "visual features without frames": ("last_k = 10", 'last_k = 10\nfeaturizer = "visual"', "rgb"),
}


@pytest.mark.parametrize("old,new,message", list(SPEC_CASES.values()), ids=list(SPEC_CASES))
def test_a_bad_spec_is_refused_before_any_trial_runs(old, new, message, tmp_path, capsys) -> None:
    spec = _spec_with(tmp_path, old, new)
    out = tmp_path / "results"
    code = main(["run", spec, "--scale", "quick", "--trials", "1", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and message in err, err
    assert not out.exists(), "a refused spec must not leave a results folder behind"


def test_a_spec_that_is_not_utf8_and_a_foreign_readme_are_refused(tmp_path, capsys) -> None:
    spec = tmp_path / "latin1.toml"
    spec.write_bytes(b'name = "caf\xe9"\n')
    assert main(["run", str(spec), "--out", str(tmp_path / "r")]) == 2
    assert "not UTF-8" in capsys.readouterr().err
    readme = tmp_path / "README.md"
    readme.write_text("my project\n")
    args = ["reproduce", "--trials", "1", "--episodes", "2", "--out", str(tmp_path)]
    assert main(args) == 2 and "not a geql reproduction index" in capsys.readouterr().err
    assert readme.read_text() == "my project\n" and not (tmp_path / "blackjack-quick").exists()


def test_a_failing_recording_leaves_the_old_file_intact(tmp_path, monkeypatch, capsys) -> None:
    from geql.cli import voxel

    old = tmp_path / "out.gif"
    old.write_bytes(b"the previous recording")

    def broken_encoder(*args, **kwargs):
        raise OSError(28, "No space left on device", str(old))

    import imageio.v3 as iio

    monkeypatch.setattr(iio, "imwrite", broken_encoder)
    code = main(["play", "visual-grid", "--record", str(old), "--width", "32", "--height", "24"])
    err = capsys.readouterr().err
    assert code == 2 and err.strip() == f"geql: error: No space left on device: {old}"
    assert old.read_bytes() == b"the previous recording"
    assert [p.name for p in tmp_path.iterdir()] == ["out.gif"]  # no temp file left either
    assert voxel.VIDEO_EXTENSIONS == (".gif", ".mp4")


def test_os_errors_are_one_line(tmp_path, monkeypatch, capsys) -> None:
    import geql.agents.base

    def full_disk(path, arrays):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(geql.agents.base, "atomic_savez", full_disk)
    code = main(["train", "nchain", "-n", "1", "--save", str(tmp_path / "a.npz")])
    err = capsys.readouterr().err
    assert code == 2 and err.strip().endswith(f"No space left on device: {tmp_path / 'a.npz'}")


def test_geql_list_into_a_closed_pipe_prints_no_traceback() -> None:
    result = subprocess.run(
        f"{sys.executable} -m geql list | head -1",
        shell=True,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.stdout.strip() and "Traceback" not in result.stderr, result.stderr
    assert "BrokenPipe" not in result.stderr
