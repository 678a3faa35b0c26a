"""The ``examples:`` section of each command's ``--help``, kept as written.

Each example is one line starting with ``geql``, optionally followed by a ``# comment``, so that
``tests/test_cli_help_examples.py`` can find every example in every ``--help`` and run it.
"""

from __future__ import annotations

import argparse

EXAMPLES_HEADING = "examples:"


def examples(*lines: str) -> str:
    """An ``examples:`` epilog of command lines, each indented two spaces."""
    return "\n".join([EXAMPLES_HEADING, *(f"  {line}" for line in lines)])


class HelpFormatter(argparse.HelpFormatter):
    """argparse's formatter, except that an ``examples:`` text keeps its lines as written.

    Descriptions are still re-wrapped to the terminal; only the examples, whose lines are
    commands to copy, are not.
    """

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if text.startswith(EXAMPLES_HEADING):
            return "\n".join(indent + line for line in text.splitlines())
        return super()._fill_text(text, width, indent)


def with_examples(*lines: str) -> dict[str, object]:
    """``add_parser`` keywords that give a command an ``examples:`` section."""
    return {"epilog": examples(*lines), "formatter_class": HelpFormatter}
