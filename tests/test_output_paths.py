"""Output paths: checked before any work, refused in one line naming the user's path, nothing lost.

Every output option of ``geql train``, ``play`` and ``render`` and ``Agent.save`` in the API:
two outputs on one file, a name ending in a separator, a symlink (written through), a file
where a folder should be, a missing or read-only folder, and an OS error on the atomic writer's
temp file (reported as the user's path, not ``.m.12492.tmp.npz``).
"""

from __future__ import annotations

import errno
import hashlib
import os
from pathlib import Path

import gymnasium as gym
import pytest

import geql
import geql.agents.base
from geql.atomic import atomic_path, atomic_write_bytes, check_output_path
from geql.cli import main
from geql.errors import ConfigError


def _digest(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and not p.is_symlink()
    }


@pytest.fixture
def no_training(monkeypatch):
    """Fail the test if any learning starts: output checks must come first."""

    def refuse(*args, **kwargs):
        raise AssertionError("training started before the output paths were checked")

    monkeypatch.setattr(geql.agents.base.Agent, "learn", refuse)


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("geql"), err
    assert "Traceback" not in err and ".tmp" not in err, err
    return lines[0]


# Each case: argv (run in tmp_path), the message's part; a file "afile", a folder "adir", an old
# model "old.npz" and a symlink "link.npz" -> "old.npz" are there, and must stay as they are.
CASES = {
    "--save and --save-best one file": (
        ["train", "nchain", "-n", "2", "--eval-every", "20", "--save", "./m.npz"]
        + ["--save-best", "m.npz"],
        "--save ./m.npz and --save-best m.npz are the same file",
    ),
    "--save-best through a symlink to --save": (
        ["train", "nchain", "-n", "2", "--eval-every", "20", "--save", "old.npz"]
        + ["--save-best", "link.npz"],
        "are the same file",
    ),
    "--eval-every past the --steps budget": (
        ["train", "nchain", "--steps", "2000", "--eval-every", "3000", "--save-best", "b.npz"],
        "--eval-every 3,000 is more env steps than the --steps budget of 2,000",
    ),
    "--eval-every past what the episodes can take": (
        ["train", "nchain", "-n", "2", "--eval-every", "100000", "--save-best", "b.npz"],
        "2 episodes of at most 1,000 steps (2,000): no evaluation would run",
    ),
    "--save-best without --eval-every": (
        ["train", "nchain", "-n", "2", "--save-best", "b.npz"],
        "--save-best needs --eval-every",
    ),
    "--save newdir/": (
        ["train", "nchain", "-n", "1", "--save", "newdir/"],
        "--save newdir/ ends in '/', a folder's name, but newdir does not exist",
    ),
    "--save afile/": (
        ["train", "nchain", "-n", "1", "--save", "afile/"],
        "--save afile/ ends in '/', a folder's name, but afile is a file",
    ),
    "--save into a folder": (
        ["train", "nchain", "-n", "1", "--save", "adir"],
        "--save adir is a directory",
    ),
    "--save-best into a missing folder": (
        ["train", "nchain", "-n", "1", "--eval-every", "20", "--save-best", "no/b.npz"],
        "cannot write --save-best no/b.npz: its folder no does not exist",
    ),
    "--save under a file": (
        ["train", "nchain", "-n", "1", "--save", "afile/sub/m.npz"],
        "cannot write --save afile/sub/m.npz: afile is a file, not a folder",
    ),
    "--save empty": (["train", "nchain", "-n", "1", "--save", ""], "--save needs a file name"),
    "--tensorboard under a file": (
        ["train", "nchain", "-n", "1", "--tensorboard", "afile/sub"],
        "cannot make --tensorboard afile/sub: afile is a file, not a folder",
    ),
    "--tensorboard under --save": (
        ["train", "nchain", "-n", "1", "--save", "m.npz", "--tensorboard", "m.npz/logs"],
        "--tensorboard m.npz/logs would be made where --save m.npz is written",
    ),
    "render --map onto --out": (
        ["render", "visual-grid", "--out", "f.png", "--map", "./f.png"],
        "--out f.png and --map ./f.png are the same file",
    ),
    "render --out newdir/": (
        ["render", "visual-grid", "--out", "newdir/"],
        "--out newdir/ ends in '/', a folder's name, but newdir does not exist",
    ),
    "render --map under a file": (
        ["render", "visual-grid", "--out", "f.png", "--map", "afile/m.png"],
        "cannot write --map afile/m.png: afile is a file, not a folder",
    ),
    "play --record into a folder": (
        ["play", "visual-grid", "--record", "adir.gif"],
        "--record adir.gif is a directory",
    ),
    "play --map into a missing folder": (
        ["play", "visual-grid", "--record", "a.gif", "--map", "no/m.png"],
        "its folder no does not exist",
    ),
}


@pytest.mark.parametrize("argv,message", list(CASES.values()), ids=list(CASES))
def test_a_bad_output_is_one_line_before_any_work(
    argv, message, tmp_path, monkeypatch, capsys, no_training
) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_bytes(b"a file")
    (tmp_path / "adir").mkdir()
    (tmp_path / "adir.gif").mkdir()
    (tmp_path / "old.npz").write_bytes(b"an old model")
    (tmp_path / "link.npz").symlink_to("old.npz")
    before = sorted(p.name for p in tmp_path.rglob("*")), _digest(tmp_path)
    assert main(argv) == 2
    line = _one_line(capsys)
    assert message in line, line
    assert (sorted(p.name for p in tmp_path.rglob("*")), _digest(tmp_path)) == before


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_folder_is_refused_before_training(tmp_path, capsys, no_training) -> None:
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        for option in ("--save", "--save-best"):
            argv = ["train", "nchain", "-n", "1", "--eval-every", "20", option, str(folder / "m")]
            assert main(argv) == 2
            assert f"cannot write {option} {folder / 'm'}: permission denied" in _one_line(capsys)
    finally:
        folder.chmod(0o755)


def test_save_best_saves_the_final_agent_when_no_evaluation_fell(tmp_path, capsys) -> None:
    # CartPole's episodes can take 500 steps, so 1,000 steps are not ruled out up front; these
    # two take a few dozen, and the final agent is evaluated and saved instead of nothing.
    best = tmp_path / "b.npz"
    argv = ["train", "CartPole-v1", "-n", "2", "--eval-every", "900", "--save-best", str(best)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("best greedy return"))
    assert "(of 1 evaluations, 10 episodes each; the final agent's: the run's" in line, line
    assert f"steps never reached --eval-every 900; saved to {best})" in line, line
    assert geql.load(best).episodes_done_ == 2


def test_a_symlink_is_written_through_and_stays_a_link(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "models").mkdir()
    target = tmp_path / "models" / "m.npz"
    target.write_bytes(b"an old model")
    Path("link.npz").symlink_to(target)
    assert main(["train", "nchain", "-n", "1", "--save", "link.npz"]) == 0
    assert "saved agent to link.npz" in capsys.readouterr().out
    assert Path("link.npz").is_symlink() and Path("link.npz").resolve() == target
    assert geql.load("link.npz").episodes_done_ == 1 == geql.load(target).episodes_done_
    # The temp file went beside the target (one filesystem, so os.replace is atomic) and is gone.
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["link.npz", "m.npz", "models"]
    # A dangling link is written through as well: its target is created.
    Path("dangling.bin").symlink_to(tmp_path / "models" / "new.bin")
    atomic_write_bytes("dangling.bin", b"new")
    assert (
        Path("dangling.bin").is_symlink()
        and (tmp_path / "models" / "new.bin").read_bytes() == b"new"
    )


@pytest.fixture
def agent():
    return geql.make_agent(gym.make("geql/NChain-v0"), "tabular")


@pytest.mark.parametrize(
    "name,message",
    [
        ("no/such/m.npz", "cannot write model file {path}: its folder {tmp}/no/such does not"),
        ("adir", "model file {path} is a directory; give a file name"),
        ("afile/m.npz", "cannot write model file {path}: {tmp}/afile is a file, not a folder"),
        ("newdir/", "model file {path} ends in '/', a folder's name, but {tmp}/newdir does not"),
    ],
)
def test_agent_save_to_an_unwritable_path_is_a_config_error_naming_it(
    agent, tmp_path, name, message
) -> None:
    (tmp_path / "adir").mkdir()
    (tmp_path / "afile").write_bytes(b"a file")
    path = f"{tmp_path}/{name}"
    with pytest.raises(ConfigError) as caught:
        agent.save(path)
    assert isinstance(caught.value, ValueError)  # ConfigError is one, as SB3 users catch
    assert message.format(path=path, tmp=tmp_path) in str(caught.value), caught.value
    assert ".tmp" not in str(caught.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["adir", "afile"]


def test_atomic_writer_names_the_target_when_its_temp_file_fails(tmp_path, monkeypatch) -> None:
    path = tmp_path / "m.npz"
    path.write_bytes(b"an old model")
    real_replace = os.replace

    def denied(src, dst):
        raise PermissionError(errno.EACCES, "Permission denied", os.fspath(src))

    monkeypatch.setattr(os, "replace", denied)
    with pytest.raises(PermissionError) as caught:
        atomic_write_bytes(path, b"new")
    monkeypatch.setattr(os, "replace", real_replace)
    assert caught.value.filename == str(path) and caught.value.errno == errno.EACCES
    assert path.read_bytes() == b"an old model"
    assert [p.name for p in tmp_path.iterdir()] == ["m.npz"]  # no temp file left
    # An error about another file (the encoder's input, say) is left as it was.
    with pytest.raises(FileNotFoundError) as other:
        with atomic_path(path):
            raise FileNotFoundError(errno.ENOENT, "No such file or directory", "/some/input")
    assert other.value.filename == "/some/input"


def test_the_trailing_separator_is_refused_by_the_writer_itself(tmp_path) -> None:
    with pytest.raises(ConfigError, match="ends in '/'"):
        atomic_write_bytes(f"{tmp_path}/newdir/", b"data")
    assert not any(tmp_path.iterdir())
    assert check_output_path(tmp_path / "ok.npz", "--save") == tmp_path / "ok.npz"
