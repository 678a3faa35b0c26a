"""Every result table in README.md and docs/, generated from the committed result files.

A table lives between two markers in the Markdown::

    <!-- table: name -->
    | ... the generated table ... |
    <!-- /table -->

and ``name`` is one of :data:`TABLES`, a function that reads its result files (the reports'
``docs/results/<spec>/summary.json``, written by ``geql report``; the benchmark scripts'
``--json`` output under ``docs/data/``) and returns the table's lines. A number in a table
therefore has one source; when a result file changes, rerun this script.

    python scripts/docs_tables.py            # rewrite every table in place
    python scripts/docs_tables.py --check    # exit 1 naming each stale table, write nothing

Where numbers come from, and which files were transcribed from earlier docs rather than
written by a script: docs/reproduction.md#where-the-numbers-come-from.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from collections.abc import Callable
from decimal import ROUND_HALF_UP, Decimal
from functools import cache
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
DATA = ROOT / "docs" / "data"

MARKER = re.compile(r"^<!-- table: ([\w-]+) -->\n(.*?)^<!-- /table -->$", re.M | re.S)


@cache
def _json(path: Path) -> Any:
    return json.loads(path.read_text(encoding="utf-8"))


def summary(spec: str) -> dict[str, Any]:
    """A report's ``summary.json``."""
    return _json(RESULTS / spec / "summary.json")


def compare_run(name: str) -> dict[str, Any]:
    """One run of ``benchmarks/compare_sb3.py --json``."""
    return _json(DATA / "compare_sb3" / f"{name}.json")


def row(cells: list[str]) -> str:
    return "|" + "|".join(f" {c} " if c else " " for c in cells) + "|"


def fixed(value: float, digits: int) -> str:
    """``value`` at ``digits`` decimals, halves rounded up as the docs were.

    The reports' summaries hold their report's 3-decimal figures, so a table at fewer decimals
    rounds twice; rounding the decimal text half up gives the figure rounded once from the
    report (16.685 to 16.69, where binary floating point gives 16.68).
    """
    quantum = Decimal(1).scaleb(-digits)
    return str(Decimal(repr(value)).quantize(quantum, rounding=ROUND_HALF_UP))


def header(titles: list[str], align: str) -> list[str]:
    rule = {"l": "---", "r": "---:"}
    return [row(titles), "|" + "|".join(rule[a] for a in align) + "|"]


def pm(value: dict[str, float] | None, digits: int, sign: str = "±") -> str:
    """``mean ± stderr`` at ``digits`` decimals; ``n/a`` where there is none."""
    if value is None:
        return "n/a"
    return f"{fixed(value['mean'], digits)} {sign} {fixed(value['stderr'], digits)}"


def significant(value: dict[str, float], figures: int, sign: str = "+-") -> str:
    """``mean +- stderr``, the mean to ``figures`` significant figures, the error alike."""
    whole = len(str(int(abs(value["mean"])))) if abs(value["mean"]) >= 1 else 1
    return pm(value, max(0, figures - whole), sign)


def bold(text: str, on: bool) -> str:
    return f"**{text}**" if on else text


def p_value(p: float) -> str:
    """Welch's p as the docs print it: two decimals, or one figure in powers of ten below 0.01."""
    if p >= 0.01:
        return f"{p:.2f}"
    mantissa, exponent = f"{p:.0e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def welch_p(a: dict[str, Any], b: dict[str, Any]) -> float:
    """Welch's two-sided p from two records' means, standard errors and seed counts."""
    from scipy import stats  # a dependency of geql; imported here to keep --help instant

    def parts(r: dict[str, Any]) -> tuple[float, float, int]:
        n = r["seeds"][1] - r["seeds"][0] + 1
        g = r["greedy_return"]
        return g["mean"], g["stderr"] * math.sqrt(n), n

    (m1, s1, n1), (m2, s2, n2) = parts(a), parts(b)
    return float(stats.ttest_ind_from_stats(m1, s1, n1, m2, s2, n2, equal_var=False).pvalue)


# --- the reports ------------------------------------------------------------------------------


def _ordered(rows: list[dict[str, Any]], order: list[str] | None) -> list[dict[str, Any]]:
    if order is None:
        return rows
    by = {r["config"]: r for r in rows}
    return [by[name] for name in order]


def report_final(spec: str, digits: int, order: list[str] | None = None) -> list[str]:
    """A report's final-performance table with each config's preset."""
    s = summary(spec)
    lines = header(["config", "preset", "whole run", f"last {s['last_k']} episodes"], "llrr")
    for r in _ordered(s["final"], order):
        cells = [r["config"], r["preset"] or "", pm(r["whole_run"], digits, "+-")]
        lines.append(row([*cells, pm(r["last_k"], digits, "+-")]))
    return lines


# The visual-grid greedy rows the reproduction page discusses, with what each row's trials did
# (read from the trials when the report was made; the summary keeps means, not trials).
GREEDY_ROWS = [
    ("booster-geql-iauu", "booster-geql-iauu (geql)", " (4 trials optimal, one -32.72)"),
    ("booster-geql-uniform", "booster-geql-uniform (geql)", " (every trial optimal)"),
    ("booster-iauu", "booster-iauu (paper preset)", ""),
    ("booster-uniform", "booster-uniform (paper preset)", ""),
    ("batchboost-uniform", "batchboost-uniform (paper preset)", ""),
    ("linear-uniform", "best paper-preset config (linear-uniform)", ""),
]


def visual_grid_greedy() -> list[str]:
    greedy = {g["config"]: g for g in summary("visual-grid")["greedy"]}
    best = max(g["greedy"]["mean"] for g in greedy.values())
    lines = header(["config", "greedy return", "the paper"], "lrr")
    for config, label, note in GREEDY_ROWS:
        g = greedy[config]
        value = pm(g["greedy"], 2 if g["greedy"]["mean"] > -100 else 1, "+-")
        paper = g["paper"]
        shown = "" if paper is None else f"{paper:g}"
        if config == "batchboost-uniform":
            shown = f"about {shown} (best baseline)"
        lines.append(row([label, bold(value, g["greedy"]["mean"] >= best - 0.1) + note, shown]))
    return lines


DEEP_LABELS = {
    "booster-geql-iauu": "GEQL, `{preset}` preset",
    "booster-iauu": "GEQL, `{preset}` preset",
    "dqn-pixels": "SB3 DQN, pixels",
    "dqn-features": "SB3 DQN, features",
    "ppo-pixels": "SB3 PPO, pixels",
    "ppo-features": "SB3 PPO, features",
}


def deep_rl(spec: str) -> list[str]:
    """GEQL against deep RL: each row labelled with the preset it ran; the best return bold."""
    s = summary(spec)
    final = {r["config"]: r for r in s["final"]}
    greedy = {r["config"]: r for r in s["greedy"]}
    cost = {r["config"]: r for r in s["compute"]}
    cpu = all(c["cpu_seconds"] for c in cost.values())
    seconds = "seconds per trial (CPU)" if cpu else "seconds per trial"
    titles = ["config", "whole run", f"last {s['last_k']} episodes", "greedy after the run"]
    lines = header([*titles, seconds, "model on disk"], "lrrrrr")
    hill = spec.startswith("hill")
    best = {
        key: max(part[c][key]["mean"] for c in DEEP_LABELS)
        for part, key in ((final, "whole_run"), (final, "last_k"), (greedy, "greedy"))
    }
    for config, label in DEEP_LABELS.items():
        f, g, c = final[config], greedy[config], cost[config]
        if cpu:
            time = f"{c['seconds']['mean']:.0f} ({c['cpu_seconds']['mean']:.3g})"
        else:
            time = f"{c['seconds']['mean']:.1f}"
        cells = [
            label.format(preset=f["preset"]),
            bold(
                pm(f["whole_run"], 2 if hill else 1, "+-"),
                f["whole_run"]["mean"] == best["whole_run"],
            ),
            bold(pm(f["last_k"], 2 if hill else 1, "+-"), f["last_k"]["mean"] == best["last_k"]),
            bold(
                pm(g["greedy"], 1, "+-") if hill else significant(g["greedy"], 4),
                g["greedy"]["mean"] == best["greedy"],
            ),
            time,
            f"{c['model_mb']:.2f} MB",
        ]
        lines.append(row(cells))
    return lines


# --- benchmarks/compare_sb3.py ----------------------------------------------------------------


def _seconds(value: float | None) -> str:
    return "" if value is None else f"{value:.1f} s"


def compare_table(name: str, columns: tuple[str, ...]) -> list[str]:
    """A compare_sb3.py run's table, the columns it printed (wall, cpu, rate) in that order."""
    titles = {
        "wall": "training wall time",
        "cpu": "training CPU time",
        "rate": "env steps/s",
    }
    lines = header(
        ["task", "method", "greedy return", *(titles[c] for c in columns)],
        "ll" + "r" * (1 + len(columns)),
    )
    for r in compare_run(name)["results"]:
        cells = [r["task"], r["method"], pm(r["greedy_return"], r["digits"])]
        for c in columns:
            if c == "rate":
                cells.append(f"{r['steps_per_s']:,.0f}")
            else:
                cells.append(_seconds(r[f"{c}_s"]))
        lines.append(row(cells))
    return lines


def compare_tests(name: str) -> list[str]:
    tests = compare_run(name)["tests"]
    first = tests[0]["a"]
    lines = header(["task", f"{first} against", "difference", "Welch p"], "llrr")
    for t in tests:
        lines.append(row([t["task"], t["b"], f"{t['difference']:+.1f}", t["p_text"]]))
    return lines


def time_floor() -> list[str]:
    titles = ["task", "method", "greedy return", "training CPU time"]
    lines = header([*titles, "learning's share (CPU time less the floor)"], "llrrr")
    results = compare_run("time-floor")["results"]
    floor = {r["task"]: r["cpu_s"] for r in results if r["method"] == "uniform random"}
    for r in results:
        share = "" if r["method"] == "uniform random" else _seconds(r["cpu_s"] - floor[r["task"]])
        cells = [r["task"], r["method"], pm(r["greedy_return"], r["digits"]), _seconds(r["cpu_s"])]
        lines.append(row([*cells, share]))
    return lines


def _record(run: str, task: str, method: str) -> dict[str, Any] | None:
    for r in compare_run(run)["results"]:
        if r["task"] == task and r["method"] == method:
            return r
    return None


# The current defaults' comparison: per task, the records of each column (run, method).
GLANCE_TASKS = [
    "CartPole-v1",
    "Acrobot-v1",
    "Blackjack",
    "n-Chain",
    "Visual Grid World (oracle cell)",
]
GLANCE_COLUMNS = [
    ("current-defaults", "geql default preset"),
    ("current-defaults", "geql long-horizon preset"),
    ("current-defaults", "sb3 dqn"),
    ("gbrl-ppo", "gbrl ppo"),
]


def _glance_cells(task: str) -> tuple[list[dict[str, Any] | None], list[str]]:
    records = [_record(run, task, method) for run, method in GLANCE_COLUMNS]
    best = max(r["greedy_return"]["mean"] for r in records if r)
    cells, marked = [], False
    for r in records:
        if r is None:
            cells.append("")
            continue
        top = r["greedy_return"]["mean"] == best and not marked  # ties: the first one only
        marked |= top
        cells.append(bold(pm(r["greedy_return"], r["digits"]), top))
    return records, cells


def _seeds(r: dict[str, Any]) -> str:
    return f"{r['seeds'][0]}-{r['seeds'][1]}"


def gbrl_table() -> list[str]:
    titles = ["task", "seeds", "geql default preset", "geql long-horizon preset", "SB3 DQN"]
    lines = header([*titles, "`gbrl ppo`", "p, defaults vs `gbrl ppo`"], "llrrrrr")
    labels = {"Blackjack": "Blackjack (exact value)", "n-Chain": "n-Chain, 1,500 steps"}
    for task in GLANCE_TASKS:
        records, cells = _glance_cells(task)
        ours, theirs = records[0], records[-1]
        p = "" if ours["greedy_return"]["stderr"] == 0 else p_value(welch_p(ours, theirs))
        lines.append(row([labels.get(task, task), _seeds(ours), *cells, p]))
    return lines


def at_a_glance() -> list[str]:
    """README's table: the first three tasks of the gbrl ppo table, one seed set per row."""
    titles = ["task (budget; seeds)", "`geql` (default)", "`geql-long-horizon`"]
    lines = header([*titles, "SB3 DQN (RL Zoo)", "PPO on GBRL's trees"], "lrrrr")
    for task in GLANCE_TASKS[:3]:
        records, cells = _glance_cells(task)
        r = records[0]
        kind = ", exact value" if r["exact"] else ""
        label = f"{task} ({r['budget']:,} steps{kind}; seeds {_seeds(r)})"
        lines.append(row([label, *(c or "not run" for c in cells)]))
    return lines


def geql_results() -> list[str]:
    """The GEQL page's results: the default preset's rows of the comparison, the paper's."""
    lines = header(["task (budget)", "seeds", "`geql` (default)", "`paper`", "source"], "llrrl")
    source = "[gbrl ppo table](../benchmarks/sb3.md#a-ppo-on-gradient-boosted-trees-gbrl-ppo)"
    for i, task in enumerate(GLANCE_TASKS[:3]):
        r = _record("current-defaults", task, "geql default preset")
        kind = ", exact value" if r["exact"] else ""
        label = f"{task} ({r['budget']:,} steps{kind})"
        lines.append(
            row(
                [
                    label,
                    _seeds(r),
                    pm(r["greedy_return"], r["digits"]),
                    "",
                    source if i == 0 else "same",
                ]
            )
        )
    paper = _record("three-seeds", "CartPole-v1", "geql paper preset")
    label = f"CartPole-v1 ({paper['budget']:,} steps)"
    cells = [label, _seeds(paper), "", pm(paper["greedy_return"], paper["digits"])]
    lines.append(row([*cells, "[first table](../benchmarks/sb3.md)"]))
    return lines


def legacy_glance() -> list[str]:
    """geql 0.1.0's README table, kept as it was: a cell's seeds differ from its row's."""
    titles = ["task (budget, seeds)", "geql defaults", "SB3 DQN (RL Zoo)", "SB3 PPO"]
    lines = header([*titles, "PPO on GBRL's trees"], "lrrrr")
    for task in GLANCE_TASKS[:3]:
        records, cells = _glance_cells(task)
        ours, long, dqn, gbrl = records
        kind = ", exact value" if ours["exact"] else ""
        label = f"{task} ({ours['budget']:,} steps{kind}, {_seeds(ours)})"
        if task == "Acrobot-v1":
            cells[0] += f" (`geql-long-horizon`: {pm(long['greedy_return'], long['digits'])})"
        if dqn is None:  # not run on these seeds: the three-seed table's mean
            dqn = _record("three-seeds", task, "sb3 dqn")
            cells[2] = f"{fixed(dqn['greedy_return']['mean'], dqn['digits'])} ({_seeds(dqn)})"
        ppo = _record("ten-seeds", task, "sb3 ppo")
        if ppo is None:
            ppo = _record("three-seeds", task, "sb3 ppo")
            shown = fixed(ppo["greedy_return"]["mean"], ppo["digits"])
        else:
            shown = pm(ppo["greedy_return"], ppo["digits"])
        lines.append(row([label, cells[0], cells[2], f"{shown} ({_seeds(ppo)})", cells[3]]))
    return lines


TABLES: dict[str, Callable[[], list[str]]] = {
    "benchmarks-legacy-glance": legacy_glance,
    "at-a-glance": at_a_glance,
    "sb3-three-seeds": lambda: compare_table("three-seeds", ("wall", "rate")),
    "sb3-three-seeds-rerun": lambda: compare_table("three-seeds-rerun", ("wall", "cpu", "rate")),
    "sb3-ten-seeds": lambda: compare_table("ten-seeds", ("wall", "cpu", "rate")),
    "sb3-ten-seeds-tests": lambda: compare_tests("ten-seeds"),
    "sb3-gbrl-ppo": gbrl_table,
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
