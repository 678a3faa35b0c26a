"""``--json PATH`` for the benchmark scripts that print a Markdown table.

The script prints its table as before, through a :class:`Recorder`, which also keeps the table's
lines; at the end it writes them to PATH (through geql.atomic) in the schema of the docs' tables
kept as data (``scripts/doctables/transcribed.py``): the columns with their number formats and
the rows with numbers, ``[mean, standard error]`` pairs and text, beside the command that made
them and the date. ``python scripts/docs_tables.py`` renders such a file back to the table the
script printed, less the padding.
"""

from __future__ import annotations

import argparse
import json
import re
import shlex
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

from geql.atomic import atomic_write_bytes, check_output_path
from geql.errors import ConfigError

UNITS = (" us", " ms", " s", "x", "%")
NUM = r"[+-]?(?:\d{1,3}(?:,\d{3})+|\d+)(?:\.\d+)?"
CELL = re.compile(
    rf"^(?P<b>\*\*)?(?P<m>{NUM})(?:\s+±\s+(?P<e>{NUM}))?"
    rf"(?P<u>{'|'.join(map(re.escape, UNITS))})?(?P<b2>\*\*)?(?P<note> \(.*)?$"
)


def add_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--json",
        type=Path,
        metavar="PATH",
        help="also write the table to PATH (for docs/data/, see scripts/docs_tables.py)",
    )


def check(parser: argparse.ArgumentParser, path: Path | None) -> None:
    """Refuse an unwritable ``--json`` path in one line (exit 2), before any work."""
    if path is not None:
        try:
            check_output_path(path, "--json")
        except ConfigError as error:
            parser.error(str(error))


def _format(text: str) -> str:
    sign = "+" if text.startswith("+") else ""
    comma = "," if "," in text else ""
    return f"{sign}{comma}.{len(text.split('.')[1]) if '.' in text else 0}f"


def _number(text: str) -> float:
    value = float(text.replace(",", ""))
    return int(value) if "." not in text else value


def parse_cell(text: str) -> dict[str, Any] | None:
    """A cell's number (or ``[mean, error]``), format, unit, bold and note; None for text."""
    m = CELL.match(text)
    if not m or bool(m["b"]) != bool(m["b2"]):
        return None
    spec = _format(m["m"])
    if m["e"] is not None and _format(m["e"]) != spec.lstrip("+"):
        return None  # mean and error at different precisions: kept as text
    value = _number(m["m"]) if m["e"] is None else [_number(m["m"]), _number(m["e"])]
    return {"value": value, "format": spec, "unit": m["u"] or "", "bold": bool(m["b"]),
            "note": m["note"] or ""}  # fmt: skip


def _cells(line: str) -> list[str]:
    return [re.sub(r"\s+", " ", c.strip()) for c in line.strip()[1:-1].split("|")]


def table(lines: list[str]) -> tuple[list[dict[str, Any]], list[list[Any]]]:
    """The columns and rows of a Markdown table's lines (header, rule, rows)."""
    titles, rules, *rows = (_cells(line) for line in lines)
    rows = [r for r in rows if r]
    columns = []
    for j, title in enumerate(titles):
        column: dict[str, Any] = {"title": title, "align": "r" if rules[j].endswith(":") else "l"}
        parsed = [p for p in (parse_cell(r[j]) for r in rows if r[j]) if p]
        if parsed:
            column["format"] = Counter(p["format"] for p in parsed).most_common(1)[0][0]
            unit = Counter(p["unit"] for p in parsed).most_common(1)[0][0]
            if unit:
                column["unit"] = unit
        columns.append(column)
    out = []
    for r in rows:
        cells: list[Any] = []
        for text, column in zip(r, columns, strict=True):
            p = parse_cell(text) if text and "format" in column else None
            if not text:
                cells.append(None)
            elif p is None:
                cells.append(text)
            else:
                extra = {k: p[k] for k in ("format", "unit") if p[k] != column.get(k, "")}
                extra |= {k: p[k] for k in ("bold", "note") if p[k]}
                cells.append({"value": p["value"], **extra} if extra else p["value"])
        out.append(cells)
    return columns, out


class Recorder:
    """``print`` that also keeps the printed table lines, to write them with :meth:`write`."""

    def __init__(self, path: Path | None, script: str) -> None:
        self.path, self.script, self.lines = path, script, []

    def __call__(self, text: str = "", **kwargs: Any) -> None:
        print(text, **kwargs)
        self.lines += [line for line in text.splitlines() if line.startswith("|")]

    def write(self) -> None:
        if self.path is None:
            return
        columns, rows = table(self.lines)
        data = {
            "script": self.script,
            "command": shlex.join(["python", self.script, *sys.argv[1:]]),
            "measured": time.strftime("%Y-%m-%d"),
            "published": "the commit that adds this file (git log --diff-filter=A -- PATH)",
            "provenance": "written by the script",
            "columns": columns,
            "rows": rows,
        }
        text = json.dumps(data, indent=2, ensure_ascii=False, allow_nan=False) + "\n"
        atomic_write_bytes(self.path, text.encode())
