"""The result tables in README.md and docs/ are the ones scripts/docs_tables.py generates."""

from __future__ import annotations

import importlib.util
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
# sit between markers. (The design notes and the performance page are not converted yet.)
CONVERTED = [
    "README.md",
    "docs/algorithms/geql.md",
    "docs/benchmarks/deep-rl.md",
    "docs/benchmarks/index.md",
    "docs/benchmarks/sb3.md",
    "docs/reproduction.md",
]
MEASURED = re.compile(r"^\|.*\d (±|\+-) \d", re.M)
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
