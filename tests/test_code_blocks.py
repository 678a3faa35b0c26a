"""Every Python code block of the README and the quick-start page runs as printed.

A page's ```python blocks run in order in one namespace (as a reader pastes them into one
session), in a fresh folder. Its ```bash blocks' ``geql`` lines are parsed by the CLI's own
parser, so an option that does not exist fails here; they are not run (their budgets are the
pages' full ones: ``tests/test_cli.py`` runs the commands themselves at small scale).
"""

from __future__ import annotations

import importlib.util
import shlex
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
QUICKSTART = ROOT / "docs" / "get-started" / "quickstart.md"


def blocks(page: Path, language: str) -> list[str]:
    """The page's fenced code blocks in ``language`` ("" for a bare fence), in order.

    A fence is a line that starts with three backticks; it opens a block (its info string is the
    language) or closes the one open.
    """
    found, language_open, lines = [], None, []
    for line in page.read_text().splitlines(keepends=True):
        if not line.startswith("```"):
            if language_open is not None:
                lines.append(line)
        elif language_open is None:
            language_open, lines = line[3:].strip(), []
        else:
            if language_open == language:
                found.append("".join(lines))
            language_open = None
    assert language_open is None, f"{page.name} has an unclosed code block"
    return found


def run_page(page: Path, folder: Path, monkeypatch, skip: tuple[str, ...] = ()) -> dict:
    """Run ``page``'s Python blocks in one namespace in ``folder``; return the namespace.

    A block containing one of ``skip`` is left out (an optional extra not installed).
    """
    monkeypatch.chdir(folder)
    names: dict = {"__name__": "__main__"}
    found = blocks(page, "python")
    assert found, f"{page.name} has no python block"
    for number, code in enumerate(found, 1):
        if any(word in code for word in skip):
            continue
        exec(compile(code, f"{page.name}, python block {number}", "exec"), names)
    return names


def test_the_extractor_finds_blocks_in_order_and_only_fenced_ones(tmp_path) -> None:
    page = tmp_path / "page.md"
    page.write_text(
        "text\n```python\na = 1\n```\n```\ngeql list\n```\n"
        "```bash\ngeql run x\n```\n```python\nb = a + 1\n```\n"
    )
    assert blocks(page, "python") == ["a = 1\n", "b = a + 1\n"]
    assert blocks(page, "bash") == ["geql run x\n"] and blocks(page, "") == ["geql list\n"]


def test_the_readme_python_blocks_run(tmp_path, monkeypatch) -> None:
    names = run_page(README, tmp_path, monkeypatch)
    returns = names["returns"]
    assert len(returns) == 500 and np.isfinite(returns).all()
    assert (tmp_path / "agent.npz").exists()
    assert names["same"].predict(names["obs"]) == (names["action"], None)


@pytest.mark.slow
def test_the_quickstart_python_blocks_run(tmp_path, monkeypatch) -> None:
    has_tensorboard = importlib.util.find_spec("tensorboard") is not None
    skip = () if has_tensorboard else ("tensorboard_log",)
    names = run_page(QUICKSTART, tmp_path, monkeypatch, skip)
    agent = names["agent"]
    # CartPole learned, not only ran: the greedy policy balances well past a random one's ~22.
    assert names["scores"].mean() > 100
    assert names["same"].predict(names["obs"]) == (names["action"], None)
    assert (tmp_path / "cartpole.npz").exists() and (tmp_path / "best.npz").exists()
    assert names["best"].evaluations and agent.episodes_done_ > len(names["returns"])
    if has_tensorboard:
        assert any((tmp_path / "runs").iterdir())


@pytest.mark.parametrize("page", [README, QUICKSTART], ids=lambda p: p.name)
def test_the_geql_lines_of_the_bash_blocks_parse(page: Path) -> None:
    from geql.cli import build_parser

    lines = [
        line.split("#", 1)[0].strip()
        for block in blocks(page, "bash") + blocks(page, "")
        for line in block.splitlines()
    ]
    commands = [shlex.split(line)[1:] for line in lines if line.startswith("geql ")]
    assert commands, f"{page.name} shows no geql command"
    parser = build_parser()
    for argv in commands:
        parser.parse_args(argv)  # an unknown option or choice exits 2 here, failing the test
