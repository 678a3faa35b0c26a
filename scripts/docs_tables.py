"""Every result table in README.md and docs/, generated from the committed result files.

A table lives between two markers in the Markdown::

    <!-- table: name -->
    | ... the generated table ... |
    <!-- /table -->

and ``name`` is one of :data:`TABLES`, a function that reads its result files and returns the
table's lines: computed from the reports' ``docs/results/<spec>/summary.json`` (written by
``geql report``; ``doctables/reports.py``) or from ``benchmarks/compare_sb3.py --json`` runs
(``doctables/compare.py``), or a table kept as data, ``docs/data/<topic>/<name>.json``, written
by a benchmark script's ``--json`` or transcribed from earlier docs (``doctables/transcribed.py``
has the schema; every such file is a table named by its stem). A number in a table
therefore has one source; when a result file changes, rerun this script.

    python scripts/docs_tables.py            # rewrite every table in place
    python scripts/docs_tables.py --check    # exit 1 naming each stale table, write nothing

Where numbers come from, and which files were transcribed from earlier docs rather than
written by a script: docs/reproduction.md#where-the-numbers-come-from.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable
from functools import partial
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the doctables package beside it

from doctables import transcribed  # noqa: E402
from doctables.common import ROOT  # noqa: E402
from doctables.compare import (  # noqa: E402
    at_a_glance,
    compare_table,
    compare_tests,
    gbrl_table,
    geql_results,
    legacy_glance,
    minatar_tree_ppo,
    time_floor,
)
from doctables.reports import (  # noqa: E402
    deep_rl,
    games_aggregate,
    games_final,
    report_final,
    visual_grid_greedy,
)
from doctables.tuning import studies_table  # noqa: E402

MARKER = re.compile(r"^<!-- table: ([\w-]+) -->\n(.*?)^<!-- /table -->$", re.M | re.S)

COMPUTED: dict[str, Callable[[], list[str]]] = {
    "benchmarks-legacy-glance": legacy_glance,
    "at-a-glance": at_a_glance,
    "sb3-three-seeds": lambda: compare_table("three-seeds", ("wall", "rate")),
    "sb3-three-seeds-rerun": lambda: compare_table("three-seeds-rerun", ("wall", "cpu", "rate")),
    "sb3-ten-seeds": lambda: compare_table("ten-seeds", ("wall", "cpu", "rate")),
    "sb3-ten-seeds-tests": lambda: compare_tests("ten-seeds"),
    "sb3-gbrl-ppo": gbrl_table,
    "minatar-tree-ppo": minatar_tree_ppo,
    "sb3-time-floor": time_floor,
    "geql-results": geql_results,
    "reproduction-blackjack": lambda: report_final("blackjack", 3),
    "reproduction-nchain": lambda: report_final(
        "nchain",
        1,
        ["rmax", "tabular-iauu", "tabular-uniform", "tabular-geql-iauu", "tabular-geql-uniform"],
    ),
    "reproduction-visual-grid": lambda: report_final("visual-grid", 1),
    "reproduction-visual-grid-greedy": visual_grid_greedy,
    "reproduction-hill-climbing": lambda: report_final("hill-climbing", 2),
    "deep-rl-visual-grid": lambda: deep_rl("visual-grid-deep"),
    "deep-rl-hill-climbing": lambda: deep_rl("hill-climbing-deep"),
    "minatar-side-by-side": lambda: games_final("minatar-side-by-side"),
    "minatar-side-by-side-aggregate": lambda: games_aggregate("minatar-side-by-side"),
    "tuning-studies": studies_table,
}
TABLES: dict[str, Callable[[], list[str]]] = {
    **COMPUTED,
    **{name: partial(transcribed.table, name) for name in transcribed.files()},
}


def documents(root: Path = ROOT) -> list[Path]:
    """README.md and every docs page but the reports, which ``geql report`` writes."""
    docs = sorted(p for p in (root / "docs").rglob("*.md") if "results" not in p.parts)
    return [root / "README.md", *docs]


def regenerate(text: str, where: str) -> tuple[str, list[str]]:
    """``text`` with each marked table generated, and the names of those that changed."""
    stale: list[str] = []

    def fill(match: re.Match[str]) -> str:
        name = match.group(1)
        if name not in TABLES:
            raise SystemExit(f"error: {where}: unknown table {name!r}; known: {sorted(TABLES)}")
        body = "\n".join(TABLES[name]()) + "\n"
        if body != match.group(2):
            stale.append(name)
        return f"<!-- table: {name} -->\n{body}<!-- /table -->"

    return MARKER.sub(fill, text), stale


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--check", action="store_true", help="write nothing; exit 1 naming each stale table"
    )
    args = parser.parse_args(argv)
    sys.path.insert(0, str(ROOT / "src"))
    from geql.atomic import atomic_write_bytes  # the writer every geql file goes through

    stale_all = []
    for path in documents():
        text = path.read_text(encoding="utf-8")
        new, stale = regenerate(text, str(path.relative_to(ROOT)))
        stale_all += [f"{path.relative_to(ROOT)}: {name}" for name in stale]
        if stale and not args.check:
            atomic_write_bytes(path, new.encode())
    for line in stale_all:
        print(("stale: " if args.check else "rewritten: ") + line)
    return 1 if args.check and stale_all else 0


if __name__ == "__main__":
    sys.exit(main())
