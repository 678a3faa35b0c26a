"""What a tuning run leaves: ``best.toml``, ``summary.json``, ``report.md`` and its two plots.

``best.toml`` is a parameter file (:func:`geql.load_params`, ``geql train --config``)::

    preset = "geql"
    approximator = "booster"
    exploration = "uniform"

    [params]
    alpha0 = 0.23
    max_depth = 3

``[params]`` holds the values the search chose and the ones the space file fixed; the preset
gives every other parameter.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path
from typing import Any

from geql.atomic import atomic_write_bytes
from geql.tuning.folder import all_results, params_key, read_result, task_costs, write_json
from geql.tuning.space import SearchSpace

BEST_TABLE_ROWS = 10


def summarize(
    study: Any,
    space: SearchSpace,
    settings: dict[str, Any],
    evaluation: dict[str, Any] | None,
    best: dict[str, Any] | None,
    optuna: Any,
    out: Path,
) -> dict[str, Any]:
    """Every number the report shows, JSON-ready (the caller adds ``invocation_seconds``).

    The CPU times sum the finished (parameters, seed) computations kept in ``out``: the study's
    on the tuning seeds, the evaluation's on the held-out seeds of the two candidates.
    """
    trials = []
    for t in study.get_trials(deepcopy=False):
        if t.user_attrs.get("geql_interrupted") or t.state.name in ("RUNNING", "WAITING"):
            continue
        trials.append(
            {
                "number": t.number,
                "state": t.state.name,
                "value": t.value,
                "values": t.user_attrs.get("values", []),
                "params": t.params,
                "error": t.user_attrs.get("error"),
                "base": bool(t.user_attrs.get("geql_base")),
                "preset": t.state.name == "COMPLETE" and space.is_preset(space.overrides(t.params)),
            }
        )
    counts = {s: sum(1 for t in trials if t["state"] == s) for s in ("COMPLETE", "PRUNED", "FAIL")}
    starts = [t.datetime_start for t in study.get_trials(deepcopy=False) if t.datetime_start]
    ends = [t.datetime_complete for t in study.get_trials(deepcopy=False) if t.datetime_complete]
    study_seconds = (max(ends) - min(starts)).total_seconds() if starts and ends else 0.0
    importance, note = _importance(study, optuna, counts["COMPLETE"], space)
    return {
        "settings": {k: v for k, v in settings.items() if k != "space"},
        "space": {
            "searched": {d.name: d.describe() for d in space.searched()},
            "fixed": {d.name: d.value for d in space.dimensions if not d.searched},
        },
        "counts": counts,
        "trials": trials,
        "best": best,
        "importance": importance,
        "importance_note": note,
        "evaluation": evaluation,
        "study_seconds": study_seconds,
        **_costs(out, settings, evaluation, best),
    }


def _costs(
    out: Path,
    settings: dict[str, Any],
    evaluation: dict[str, Any] | None,
    best: dict[str, Any] | None,
) -> dict[str, Any]:
    records = all_results(out)
    tuning = set(settings["tune_seeds"])
    study = task_costs([r for r in records if r["seed"] in tuning])
    found: dict[str, Any] = {
        "study_tasks": study["tasks"],
        "study_cpu_seconds": study["cpu_seconds"],
        "evaluation_tasks": 0,
        "evaluation_task_seconds": 0.0,
        "evaluation_cpu_seconds": None,
    }
    if evaluation is not None and best is not None:
        candidates = [{}] if evaluation["tuned_is_preset"] else [{}, best["params"]]
        held_out = [
            r
            for overrides in candidates
            for seed in evaluation["seeds"]
            if (r := read_result(out, params_key(overrides), seed)) is not None
        ]
        costs = task_costs(held_out)
        found |= {
            "evaluation_tasks": costs["tasks"],
            "evaluation_task_seconds": costs["seconds"],
            "evaluation_cpu_seconds": costs["cpu_seconds"],
        }
    return found


def _importance(
    study: Any, optuna: Any, complete: int, space: SearchSpace
) -> tuple[dict[str, float] | None, str | None]:
    if not space.searched():
        return None, "nothing is searched"
    if complete < 2:
        return None, f"too few complete trials ({complete}) to estimate importance"
    try:
        found = optuna.importance.get_param_importances(study)
    except (RuntimeError, ValueError) as error:
        return None, f"not estimated: {error}"
    return {name: float(value) for name, value in found.items()}, None


def toml_value(value: Any) -> str:
    """A scalar as TOML writes it (strings quoted, floats with their full digits)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    return json.dumps(str(value))


def best_toml(space: SearchSpace, params: dict[str, Any]) -> str:
    """The parameter file for ``params`` over the space's preset and components."""
    lines = [
        f"preset = {toml_value(space.preset)}",
        f"approximator = {toml_value(space.approximator)}",
    ]
    if space.exploration is not None:
        lines.append(f"exploration = {toml_value(space.exploration)}")
    lines += ["", "[params]"] + [f"{k} = {toml_value(v)}" for k, v in sorted(params.items())]
    return "\n".join(lines) + "\n"


def write_outputs(out: Path, summary: dict[str, Any], space: SearchSpace) -> dict[str, Path]:
    """Write the run's outputs; their paths by name (``best`` only if a trial completed)."""
    paths = {"summary": out / "summary.json", "report": out / "report.md"}
    if summary["best"] is not None:
        paths["best"] = out / "best.toml"
        atomic_write_bytes(paths["best"], best_toml(space, summary["best"]["params"]).encode())
    paths["history"] = _history_plot(out / "history.png", summary["trials"])
    if summary["importance"]:
        paths["importance"] = _importance_plot(out / "importance.png", summary["importance"])
    write_json(paths["summary"], summary)
    atomic_write_bytes(paths["report"], render(summary, paths).encode())
    return paths


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    atomic_write_bytes(path, buffer.getvalue())
    return path


def _history_plot(path: Path, trials: list[dict[str, Any]]) -> Path:
    from matplotlib.figure import Figure  # no pyplot: no GUI backend, no global state

    fig = Figure(figsize=(6, 3.5))
    ax = fig.add_subplot()
    done = [t for t in trials if t["state"] == "COMPLETE"]
    if done:
        numbers = [t["number"] for t in done]
        values = [t["value"] for t in done]
        best, running = [], -math.inf
        for value in values:
            running = max(running, value)
            best.append(running)
        ax.scatter(numbers, values, s=12, color="tab:blue", label="complete trial")
        ax.step(numbers, best, where="post", color="tab:red", label="best so far")
        ax.legend(loc="lower right")
    pruned = [t for t in trials if t["state"] == "PRUNED" and t["values"]]
    if pruned:
        ax.scatter(
            [t["number"] for t in pruned],
            [sum(t["values"]) / len(t["values"]) for t in pruned],
            s=12,
            marker="x",
            color="grey",
            label="pruned (mean so far)",
        )
        ax.legend(loc="lower right")
    ax.set_xlabel("trial")
    ax.set_ylabel("objective (mean over tuning seeds)")
    return _save(fig, path)


def _importance_plot(path: Path, importance: dict[str, float]) -> Path:
    from matplotlib.figure import Figure

    names = list(importance)[::-1]
    fig = Figure(figsize=(6, 0.4 * len(names) + 1))
    ax = fig.add_subplot()
    ax.barh(names, [importance[n] for n in names], color="tab:blue")
    ax.set_xlabel("importance (Optuna's fANOVA share of the objective's variance)")
    return _save(fig, path)


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _mean_se(side: dict[str, Any]) -> str:
    se = side["stderr"]
    return f"{side['mean']:.4g} ± {se:.3g}" if se is not None else f"{side['mean']:.4g}"


def render(summary: dict[str, Any], paths: dict[str, Path]) -> str:
    """``report.md``."""
    s = summary["settings"]
    counts = summary["counts"]
    lines = [
        f"# Tuning {s['approximator']}"
        + (f" with {s['exploration']}" if s["exploration"] else "")
        + f" on {s['env_id']}",
        "",
        f"Study `{s['study_name']}`: {counts['COMPLETE']} complete, {counts['PRUNED']} pruned, "
        f"{counts['FAIL']} failed trials; base preset `{s['preset']}`; metric `{s['metric']}`; "
        f"{s['budget']:,} env steps per seed; tuning seeds {s['tune_seeds']}.",
        "",
        *_costs_lines(summary),
        "",
        "## Held-out evaluation",
        "",
    ]
    lines += _evaluation_lines(summary)
    lines += ["", "## History", "", "![best value so far](history.png)", ""]
    lines += ["## Hyperparameter importance", ""]
    if summary["importance"]:
        lines += ["![importance](importance.png)", "", "| parameter | importance |", "|---|---|"]
        lines += [f"| {k} | {v:.3f} |" for k, v in summary["importance"].items()]
    else:
        lines.append(f"Not shown: {summary['importance_note']}.")
    lines += _best_table(summary)
    lines += ["", "## Search space", "", "| parameter | searched over |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in summary["space"]["searched"].items()]
    fixed = ", ".join(f"{k} = {v!r}" for k, v in summary["space"]["fixed"].items())
    lines += ["", f"Fixed: {fixed}." if fixed else "Nothing fixed."]
    if "best" in paths:
        lines += [
            "",
            "The best parameters are in `best.toml`: `geql train ENV --config best.toml`.",
        ]
    return "\n".join(lines) + "\n"


def _seconds(value: float | None) -> str:
    return "n/a" if value is None else f"{value:,.1f} s"


def _costs_lines(summary: dict[str, Any]) -> list[str]:
    """What the study cost: wall time and, the honest cost on a shared machine, CPU time."""
    # Summaries written before invocation_seconds called it evaluation_seconds.
    invocation = summary.get("invocation_seconds", summary.get("evaluation_seconds"))
    return [
        "| cost | wall time | CPU time | tasks |",
        "|---|---|---|---|",
        f"| study (first trial's start to last trial's end, across resumes) | "
        f"{_seconds(summary['study_seconds'])} | "
        f"{_seconds(summary.get('study_cpu_seconds'))} | {summary.get('study_tasks', 'n/a')} |",
        f"| held-out evaluation (its tasks' sum) | "
        f"{_seconds(summary.get('evaluation_task_seconds'))} | "
        f"{_seconds(summary.get('evaluation_cpu_seconds'))} | "
        f"{summary.get('evaluation_tasks', 'n/a')} |",
        f"| this invocation (everything it did) | {_seconds(invocation)} | | |",
        "",
        "CPU time is the workers' process time over each finished (parameters, seed) task of "
        "this folder, summed (failed attempts not counted; n/a: a task recorded before geql "
        "kept it). The wall time depends on what else the machine runs; the CPU time much less.",
    ]


def _evaluation_lines(summary: dict[str, Any]) -> list[str]:
    s, evaluation = summary["settings"], summary["evaluation"]
    if evaluation is None:
        return ["No trial completed: nothing to evaluate."]
    seeds = evaluation["seeds"]
    disjoint = (
        f"**The tuning seeds {s['tune_seeds']} and these evaluation seeds are disjoint**: the "
        "search never saw them, so this is not the number the search maximised."
    )
    if evaluation.get("tuned_is_preset"):
        return [
            f"**Tuned = the preset: the search found nothing better on the tuning seeds.** The "
            f"best trial ({summary['best']['number']}) has the preset `{s['preset']}`'s values, "
            f"so its parameters were trained once on the held-out seeds {seeds}, with the same "
            f"budget and metric. {disjoint}",
            "",
            "| parameters | mean ± standard error | seeds |",
            "|---|---|---|",
            f"| tuned = defaults (`{s['preset']}`) | {_mean_se(evaluation['defaults'])} | "
            f"{len(seeds)} |",
        ]
    welch = evaluation["welch"]
    return [
        f"The best trial's parameters and the preset's, each trained on the held-out seeds "
        f"{seeds} with the same budget and metric. {disjoint}",
        "",
        "| parameters | mean ± standard error | seeds |",
        "|---|---|---|",
        f"| tuned (trial {summary['best']['number']}) | {_mean_se(evaluation['tuned'])} | "
        f"{len(seeds)} |",
        f"| defaults (`{s['preset']}`) | {_mean_se(evaluation['defaults'])} | {len(seeds)} |",
        "",
        f"Welch's t-test, tuned against defaults: t = {_fmt(welch['t'])}, p = {_fmt(welch['p'])}.",
    ]


def _best_table(summary: dict[str, Any]) -> list[str]:
    done = sorted(
        (t for t in summary["trials"] if t["state"] == "COMPLETE"),
        key=lambda t: t["value"],
        reverse=True,
    )[:BEST_TABLE_ROWS]
    lines = ["", "## Best trials", ""]
    if not done:
        return lines + ["None completed."]
    names = sorted({k for t in done for k in t["params"]})
    lines += [
        "| trial | value | " + " | ".join(names) + " |",
        "|---" * (len(names) + 2) + "|",
    ]
    for t in done:
        base = " (preset)" if t.get("preset", t["base"]) else ""
        row = [f"{t['number']}{base}", _fmt(t["value"])] + [_fmt(t["params"].get(n)) for n in names]
        lines.append("| " + " | ".join(row) + " |")
    failed = [t for t in summary["trials"] if t["state"] == "FAIL"]
    if failed:
        lines += ["", "Failed trials: " + "; ".join(f"{t['number']}: {t['error']}" for t in failed)]
    return lines
