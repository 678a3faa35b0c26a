"""Progress bars: shown on a terminal, not in a pipe or a log (tqdm's ``disable=None``)."""

from __future__ import annotations

import io
import sys

import pytest

from geql.cli import main


class Terminal(io.StringIO):
    """A stderr that says it is a terminal, as a console's is."""

    def isatty(self) -> bool:
        return True


def _stderr_of(argv: list[str], monkeypatch, *, terminal: bool) -> str:
    err = Terminal() if terminal else io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    assert main(argv) == 0, err.getvalue()
    return err.getvalue()


TRAIN = ["train", "nchain", "-n", "2"]


@pytest.mark.parametrize(
    "options,terminal,shown",
    [
        ([], True, True),  # the default on a terminal: a bar
        ([], False, False),  # the default in a pipe: none
        (["--progress"], False, True),
        (["--no-progress"], True, False),
    ],
)
def test_train_shows_a_progress_bar_on_a_terminal(options, terminal, shown, monkeypatch) -> None:
    err = _stderr_of([*TRAIN, *options], monkeypatch, terminal=terminal)
    assert ("booster-uniform: 100%" in err) is shown, err


@pytest.mark.parametrize("terminal,options,shown", [(True, [], True), (False, [], False),
                                                     (True, ["--no-progress"], False)])  # fmt: skip
def test_run_shows_a_progress_bar_on_a_terminal(
    terminal, options, shown, tmp_path, monkeypatch
) -> None:
    argv = ["run", "nchain", "--trials", "1", "--episodes", "2", "--workers", "1"]
    err = _stderr_of([*argv, *options, "--out", str(tmp_path)], monkeypatch, terminal=terminal)
    assert ("nchain (quick): 100%" in err) is shown, err
