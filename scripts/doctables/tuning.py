"""The tuning studies' table, from ``geql tune``'s ``summary.json`` under docs/results/tune/.

Each study's held-out evaluation (the tuned parameters and the base preset's, on seeds the
search never saw) sits beside SB3 DQN on the same task, budget and seeds, measured by
``benchmarks/compare_sb3.py`` (RL Zoo's hyperparameters for the task), and one DQN training
run's wall time beside the whole study's wall and CPU time.
"""

from __future__ import annotations

import statistics
from typing import Any

from .common import RESULTS, compare_run, fixed, header, p_value, read_json, row

TUNE = RESULTS / "tune"
# The DQN records beside each task: its held-out return (the seeds the studies evaluate on) and
# one training run's wall time, from two committed compare_sb3 runs.
DQN_RETURNS = "current-defaults"
DQN_TIMES = "ten-seeds"


def studies() -> list[dict[str, Any]]:
    """Every committed study's summary, in folder order."""
    return [read_json(p) for p in sorted(TUNE.glob("*/summary.json"))]


def _dqn(task: str, run: str) -> dict[str, Any] | None:
    found = [
        r
        for r in compare_run(run)["results"]
        if r["task"] == task and r["method"] == "sb3 dqn" and r["budget"] == 30_000
    ]
    return found[0] if found else None


def _held_out(value: dict[str, Any], digits: int) -> str:
    """``mean ± s.e.``, and the median where the per-seed values are kept (one seed that never
    learns moves a mean of 20 far more than it moves what most seeds do)."""
    shown = f"{fixed(value['mean'], digits)} ± {fixed(value['stderr'], digits)}"
    if value.get("values"):
        shown += f"; median {fixed(float(statistics.median(value['values'])), digits)}"
    return shown


def _seeds(seeds: list[int]) -> str:
    contiguous = seeds == list(range(seeds[0], seeds[0] + len(seeds)))
    return f"{seeds[0]}-{seeds[-1]}" if contiguous else ", ".join(map(str, seeds))


def _is_preset(evaluation: dict[str, Any]) -> bool:
    """The best trial is the preset (a summary from before the field: not said, so no)."""
    return bool(evaluation.get("tuned_is_preset"))


def _tuned_cell(evaluation: dict[str, Any]) -> str:
    seeds = f"(seeds {_seeds(evaluation['seeds'])})"
    if _is_preset(evaluation):
        return f"= the preset: the search found nothing better {seeds}"
    return f"{_held_out(evaluation['tuned'], 1)} {seeds}"


def _minutes(seconds: float | None) -> str:
    """``n/a``: a study tuned before geql recorded its tasks' CPU time."""
    return "n/a" if seconds is None else f"{seconds / 60:.1f} min"


def studies_table() -> list[str]:
    """One row per study: search, held-out tuned and defaults, DQN, and their costs."""
    titles = [
        "task (budget)",
        "study",
        "tuned (held-out seeds): mean ± s.e.; median",
        "defaults (the base preset)",
        "Welch p",
        "SB3 DQN (same seeds)",
        "study wall time",
        "study CPU time",
        "one DQN run",
    ]
    lines = header(titles, "llrrrrrrr")
    for s in studies():
        settings, evaluation, counts = s["settings"], s["evaluation"], s["counts"]
        task = settings["env_id"]
        study = (
            f"{settings['approximator']}, `{settings['preset']}` base; "
            f"{counts['COMPLETE']} complete, {counts['PRUNED']} pruned, {counts['FAIL']} failed "
            f"x {len(settings['tune_seeds'])} tuning seeds ({_seeds(settings['tune_seeds'])})"
        )
        dqn, dqn_time = _dqn(task, DQN_RETURNS), _dqn(task, DQN_TIMES)
        dqn_cell = "not measured"
        if dqn is not None:
            first, last = dqn["seeds"]
            dqn_cell = f"{_held_out(dqn['greedy_return'], 1)} (seeds {first}-{last})"
        time_cell = ""
        if dqn_time is not None:
            time_cell = f"{dqn_time['wall_s']:.0f} s wall, {dqn_time['cpu_s']:.0f} s CPU"
        lines.append(
            row(
                [
                    f"{task} ({settings['budget']:,} steps)",
                    study,
                    _tuned_cell(evaluation),
                    _held_out(evaluation["defaults"], 1),
                    "" if _is_preset(evaluation) else p_value(evaluation["welch"]["p"]),
                    dqn_cell,
                    _minutes(s["study_seconds"]),
                    _minutes(s.get("study_cpu_seconds")),
                    time_cell,
                ]
            )
        )
    return lines
