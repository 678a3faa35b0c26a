"""Tables kept as data: ``docs/data/<script-or-topic>/<name>.json`` rendered by one function.

A benchmark script's ``--json PATH`` writes this schema, and the tables measured before the
scripts had that option were transcribed into it (each file's ``provenance`` says which)::

    {"script": "benchmarks/...", "command": "python benchmarks/... --seeds 10",
     "measured": "2026-12-18 ...", "published": "<commit> (git log -S ...)",
     "provenance": "written by the script" | "transcribed from <page> at commit <hash>",
     "columns": [{"title": "variant", "align": "l"},
                 {"title": "greedy return", "align": "r", "format": ".1f", "unit": " s"}],
     "rows": [["geql", [425.0, 13.7], 7.5, null, "7 of 30"], ...]}

A cell is ``null`` (empty), a string (shown as it is: a label, or a measurement given in words),
a number or ``[mean, standard error]`` (shown with the column's ``format``, a Python format
spec, and ``unit``: ``425.0 ± 13.7``), or ``{"value": ..., "format": ..., "unit": ...,
"bold": true, "note": " (p = 0.01)"}`` where one cell differs from its column. The table's
name is the file's stem, so each name is used by one file.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Any

from .common import DATA, read_json, row

RULE = {"l": "---", "r": "---:", "c": ":---:"}


def number(value: float | list[float], format_spec: str) -> str:
    """A number, or ``mean ± error`` (the error without a sign), in ``format_spec``."""
    if isinstance(value, list):
        mean, error = value
        return f"{mean:{format_spec}} ± {error:{format_spec.lstrip('+')}}"
    return f"{value:{format_spec}}"


def cell(value: Any, column: dict[str, Any]) -> str:
    if value is None:
        return ""
    if isinstance(value, str):
        return value
    spec = value if isinstance(value, dict) else {"value": value}
    text = number(spec["value"], spec.get("format", column.get("format", "g")))
    text += spec.get("unit", column.get("unit", ""))
    if spec.get("bold"):
        text = f"**{text}**"
    return text + spec.get("note", "")


def render(data: dict[str, Any]) -> list[str]:
    """A data file's table: a header, the alignment rule, a line per row."""
    columns = data["columns"]
    lines = [row([c["title"] for c in columns])]
    lines.append("|" + "|".join(RULE[c["align"]] for c in columns) + "|")
    for values in data["rows"]:
        if len(values) != len(columns):
            raise ValueError(f"a row of {len(values)} cells under {len(columns)} columns")
        lines.append(row([cell(v, c) for v, c in zip(values, columns, strict=True)]))
    return lines


@cache
def files() -> dict[str, Path]:
    """Every data file holding a table (``columns`` and ``rows``), by the table's name."""
    found: dict[str, Path] = {}
    for path in sorted(DATA.rglob("*.json")):
        data = read_json(path)
        if isinstance(data, dict) and "columns" in data and "rows" in data:
            if path.stem in found:
                raise SystemExit(
                    f"error: two tables named {path.stem!r}: {found[path.stem]}, {path}"
                )
            found[path.stem] = path
    return found


def table(name: str) -> list[str]:
    return render(read_json(files()[name]))
