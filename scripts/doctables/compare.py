"""The tables computed from the `benchmarks/compare_sb3.py --json` runs in docs/data/compare_sb3."""

from __future__ import annotations

from typing import Any

from .common import bold, compare_run, fixed, header, p_value, pm, row, welch_p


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


def minatar_tree_ppo() -> list[str]:
    """The tree-based PPO beside GEQL on MinAtar: one compare_sb3.py run per game."""
    lines = header(
        ["task", "method", "seeds", "greedy return", "training CPU time", "env steps/s"], "llrrrr"
    )
    for game in ("breakout", "asterix"):
        for r in compare_run(f"minatar-{game}")["results"]:
            cells = [r["task"], r["method"], str(len(r["returns"])), pm(r["greedy_return"], 2)]
            lines.append(row([*cells, _seconds(r["cpu_s"]), f"{r['steps_per_s']:,.0f}"]))
    return lines
