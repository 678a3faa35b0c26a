"""The result tables in README.md and docs/ are the ones scripts/docs_tables.py generates."""

from __future__ import annotations

import importlib.util
import json
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("docs_tables", ROOT / "scripts" / "docs_tables.py")
docs_tables = importlib.util.module_from_spec(_spec)
sys.modules["docs_tables"] = docs_tables
_spec.loader.exec_module(docs_tables)

# Pages whose every measured table is generated: a table row with a "mean ± error" there must
# sit between markers.
CONVERTED = [
    "README.md",
    "docs/algorithms/geql.md",
    "docs/benchmarks/deep-rl.md",
    "docs/benchmarks/index.md",
    "docs/benchmarks/performance.md",
    "docs/benchmarks/sb3.md",
    "docs/design-notes/defaults.md",
    "docs/design-notes/exploration.md",
    "docs/design-notes/horizon.md",
    "docs/design-notes/long-runs.md",
    "docs/guide/environments/gymnasium.md",
    "docs/reproduction.md",
    "docs/voxel.md",
]
# Every table kept as data says where it came from.
PROVENANCE = ("command", "measured", "published", "provenance")
# An indented row (a table inside a list item) and padded cells count as well.
MEASURED = re.compile(r"^[ \t]*\|.*\d\s+(±|\+-)\s+\d", re.M)
# Decision tables: each row a choice and why, where the why may quote a measurement in prose.
DECISION = "| choice | value | why |"


def _outside_markers(text: str) -> str:
    """``text`` less its generated tables and its decision tables."""
    text = docs_tables.MARKER.sub("", text)
    return re.sub(re.escape(DECISION) + r"\n(\|.*\n)*", "", text)


def test_every_committed_table_is_the_generated_one(capsys):
    status = docs_tables.main(["--check"])
    assert status == 0, (
        "stale tables; run python scripts/docs_tables.py:\n" + capsys.readouterr().out
    )


def test_every_table_name_is_used_once():
    used = [
        m.group(1)
        for path in docs_tables.documents()
        for m in docs_tables.MARKER.finditer(path.read_text(encoding="utf-8"))
    ]
    assert sorted(used) == sorted(docs_tables.TABLES)


def test_a_table_edited_by_hand_is_reported_stale():
    page = (ROOT / "docs" / "benchmarks" / "sb3.md").read_text(encoding="utf-8")
    edited = page.replace("| **425.0 ± 13.7** |", "| **426.0 ± 13.7** |", 1)
    assert edited != page
    fixed, stale = docs_tables.regenerate(edited, "sb3.md")
    assert stale == ["sb3-gbrl-ppo"] and fixed == page


def test_an_unknown_table_name_is_refused():
    with pytest.raises(SystemExit, match="unknown table 'nope'"):
        docs_tables.regenerate("<!-- table: nope -->\n| a |\n<!-- /table -->\n", "x.md")


@pytest.mark.parametrize("page", CONVERTED)
def test_measured_tables_of_converted_pages_are_generated(page):
    text = (ROOT / page).read_text(encoding="utf-8")
    outside = _outside_markers(text)
    assert not MEASURED.findall(outside), [m.group(0) for m in MEASURED.finditer(outside)]


def test_the_deep_rl_rows_name_the_preset_they_ran():
    page = (ROOT / "docs" / "benchmarks" / "deep-rl.md").read_text(encoding="utf-8")
    assert page.count("| GEQL, `geql-v1` preset |") == 2
    assert "geql-v1 defaults |" not in page


@pytest.mark.parametrize("name", sorted(docs_tables.transcribed.files()))
def test_every_data_table_names_its_source(name):
    data = json.loads(docs_tables.transcribed.files()[name].read_text(encoding="utf-8"))
    missing = [key for key in PROVENANCE if not data.get(key)]
    assert not missing, f"{name}: no {missing}"
    assert data["provenance"].startswith(("transcribed from docs/", "written by the script"))


def test_an_edited_data_table_makes_its_page_stale():
    path = docs_tables.transcribed.files()["defaults-first"]
    data = json.loads(path.read_text(encoding="utf-8"))
    page = (ROOT / "docs" / "design-notes" / "defaults.md").read_text(encoding="utf-8")
    assert "| geql-v1 | 222.0 ± 26.5 |" in page
    data["rows"][1][1] = [222.1, 26.5]
    lines = docs_tables.transcribed.render(data)
    assert "| geql-v1 | 222.1 ± 26.5 |" in lines[3]


def test_a_data_cell_renders_its_column_format_and_its_overrides():
    columns = [
        {"title": "a", "align": "l"},
        {"title": "b", "align": "r", "format": ".1f", "unit": " s"},
    ]
    data = {
        "columns": columns,
        "rows": [
            ["x", 3],
            ["y", {"value": [2, 0.25], "format": "+.2f", "bold": True, "note": " (p = 0.1)"}],
            [None, None],
        ],
    }
    assert docs_tables.transcribed.render(data) == [
        "| a | b |",
        "|---|---:|",
        "| x | 3.0 s |",
        "| y | **+2.00 ± 0.25 s** (p = 0.1) |",
        "| | |",
    ]
    data["rows"].append(["too", "many", "cells"])
    with pytest.raises(ValueError, match="3 cells under 2 columns"):
        docs_tables.transcribed.render(data)


def test_a_script_table_written_with_json_renders_back_to_what_it_printed():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import table_json  # benchmarks/table_json.py, the scripts' --json writer

    printed = [
        "| variant | CartPole greedy | Blackjack | time |",
        "|---|---:|---:|---:|",
        "| paper |     10.0 ±   0.2 | -0.1890 | 35 s |",
        "| **geql** | **320.6 ± 23.6** (p = 0.01) | -0.1296 | 193 s |",
        "| words | 7 of 30 | | 1,234 s |",
    ]
    columns, rows = table_json.table(printed)
    assert rows[0][1] == [10.0, 0.2] and rows[1][1]["bold"] and rows[2][2] is None
    rendered = docs_tables.transcribed.render({"columns": columns, "rows": rows})
    assert rendered == [line.replace("     10.0 ±   0.2", " 10.0 ± 0.2") for line in printed]


def test_the_preset_choice_quotes_only_figures_the_docs_measured():
    # The decision table on the presets page keeps its evidence in words; each "mean ± error" it
    # quotes must be a generated table's, or a design note's figure given beside its command.
    generated = "\n".join(line for make in docs_tables.TABLES.values() for line in make())
    notes = "\n".join(
        p.read_text(encoding="utf-8") for p in (ROOT / "docs" / "design-notes").glob("*.md")
    )
    sources = (generated + notes).replace("+-", "±")
    page = (ROOT / "docs" / "guide" / "presets.md").read_text(encoding="utf-8")
    decision = page.split("\n## ")[0]
    quoted = re.findall(r"-?\d[\d,.]* ± \d[\d.]*\d", decision)
    assert quoted, "the presets page quotes no figure: update this test"
    assert [q for q in quoted if q not in sources] == []
