"""``geql run`` / ``reproduce``: the quick scale by default, said in --help; --dry-run."""

from __future__ import annotations

import argparse

import pytest

from geql.cli import build_parser, main


def _help(command: str) -> str:
    (commands,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    return " ".join(commands.choices[command].format_help().split())


@pytest.mark.parametrize("command", ["run", "reproduce"])
def test_the_default_scale_is_quick_and_help_says_so(command) -> None:
    argv = [command, "nchain"] if command == "run" else [command]
    assert build_parser().parse_args(argv).scale == "quick"
    assert "default: quick" in _help(command)


def test_a_spec_without_the_default_scale_names_the_one_it_has(tmp_path, capsys) -> None:
    assert main(["run", "visual-grid-deep", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "geql: error: spec 'visual-grid-deep' has no quick scale (the default); give --scale paper"
    ]
    assert not (tmp_path / "r").exists()


def test_run_dry_run_prints_the_plan_and_writes_nothing(tmp_path, capsys) -> None:
    out = tmp_path / "results"
    assert main(["run", "blackjack", "--scale", "paper", "--dry-run", "--out", str(out)]) == 0
    assert capsys.readouterr().out == (
        "blackjack at paper scale: 10 configs x 100 trials x 500 episodes (1,000 trials) -> "
        f"{out / 'blackjack'}; dry run: nothing run\n"
    )
    assert not out.exists()


def test_run_dry_run_still_refuses_bad_arguments(tmp_path, capsys) -> None:
    argv = ["run", "nchain", "--episodes", "10000000000", "--dry-run", "--out", str(tmp_path)]
    assert main(argv) == 2
    assert "at most" in capsys.readouterr().err


def test_reproduce_dry_run_lists_each_spec_and_writes_nothing(tmp_path, capsys) -> None:
    out = tmp_path / "results"
    assert main(["reproduce", "--dry-run", "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("blackjack at quick scale: 10 configs x 30 trials x 300 episodes")
    assert "visual-grid-deep: would be skipped (it has no quick scale" in lines[-2]
    assert lines[-1] == f"index: {out / 'README.md'}; dry run: nothing run"
    assert not out.exists()
