"""Every example in every ``--help`` runs.

The examples are read from the help text itself (the lines under ``examples:`` that start with
``geql``), so an example added to a command is run here without a change to this file. Each runs
in a fresh folder, after the example that makes the file it reads (``PREREQUISITES``). Those that
would run for hours (the paper's scale, a whole reproduction) run with ``--dry-run`` appended, the
documented option that checks every argument and prints what would run; every other example runs
as written.
"""

from __future__ import annotations

import argparse
import shlex

import pytest

from geql.cli import build_parser, main
from geql.cli.help import EXAMPLES_HEADING


def _parsers() -> dict[str, argparse.ArgumentParser]:
    """``geql`` and each of its subcommands, by name ("" for ``geql`` itself)."""
    parser = build_parser()
    (commands,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return {"": parser, **commands.choices}


def _examples(parser: argparse.ArgumentParser) -> list[str]:
    lines = parser.format_help().splitlines()
    if EXAMPLES_HEADING not in lines:
        return []
    after = lines[lines.index(EXAMPLES_HEADING) + 1 :]
    return [line.strip() for line in after if line.startswith("  geql ")]


def _command(line: str) -> list[str]:
    """An example's arguments after ``geql``, its ``# comment`` dropped."""
    words = shlex.split(line, comments=True)
    assert words[0] == "geql", line
    return words[1:]


def _key(line: str) -> str:
    """An example without its comment: ``geql --help`` repeats some of the commands' examples."""
    return shlex.join(["geql", *_command(line)])


EXAMPLES = list(dict.fromkeys(_key(line) for p in _parsers().values() for line in _examples(p)))

# The examples that read a file another example writes: that one runs first.
PREREQUISITES = {
    "geql evaluate blackjack.npz": "geql train blackjack --eval 1000 --save blackjack.npz",
    "geql evaluate blackjack.npz blackjack -n 200 -s 1": (
        "geql train blackjack --eval 1000 --save blackjack.npz"
    ),
    "geql report results/nchain-quick": "geql run nchain --trials 10",
}

# Hours of work as written: run with --dry-run appended (and --dry-run checked to be an option).
# An example that shows --dry-run itself is listed too, to be checked to write nothing.
DRY_RUN = {
    "geql run blackjack --scale paper --workers 4",
    "geql run visual-grid-deep --scale paper",
    "geql reproduce",
    "geql reproduce --scale paper --workers 8",
    "geql tune Acrobot-v1 --trials 40 --budget 30000 --seeds 3 --eval-seeds 20 --dry-run",
}

# Over ~5 s each on two cores, measured with --durations (their prerequisite included).
SLOW = {
    "geql report results/nchain-quick",
    "geql play visual-grid --agent random --episodes 2 --record episodes.gif --fps 4",
    "geql tune CartPole-v1 --trials 4 --budget 600 --seeds 2 --eval-seeds 2",
    "geql tune CartPole-v1 -a sb3-dqn --trials 2 --budget 600 --seeds 1 --eval-seeds 2",
}


def test_every_command_has_examples_and_each_parses() -> None:
    for name, parser in _parsers().items():
        assert _examples(parser), f"`geql {name} --help` has no examples: add with_examples(...)"
    for line in EXAMPLES:
        build_parser().parse_args(_command(line))  # an unknown option exits 2


def test_the_tables_name_only_examples_that_exist() -> None:
    for line in [*PREREQUISITES, *PREREQUISITES.values(), *DRY_RUN, *SLOW]:
        assert line in EXAMPLES, f"{line!r} is not an example in any --help any more"


def _cases() -> list:
    return [
        pytest.param(line, marks=[pytest.mark.slow] if line in SLOW else [], id=line)
        for line in EXAMPLES
    ]


@pytest.mark.parametrize("example", _cases())
def test_every_help_example_runs(example, tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)
    if example in PREREQUISITES:
        assert main(_command(PREREQUISITES[example])) == 0, capsys.readouterr().err
    argv = _command(example)
    if example in DRY_RUN:
        argv.append("--dry-run")
    code = main(argv)
    captured = capsys.readouterr()
    assert code == 0, f"{example} exited {code}: {captured.err}"
    assert "Traceback" not in captured.err
    if example in DRY_RUN:
        assert "dry run: nothing run" in captured.out and not (tmp_path / "results").exists()
