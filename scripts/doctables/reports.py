"""The tables computed from the reports' ``docs/results/<spec>/summary.json``."""

from __future__ import annotations

from typing import Any

from .common import bold, fixed, header, pm, row, significant, summary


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


def _interval(value: dict[str, float], digits: int) -> str:
    """An rliable point estimate with its 95% interval."""
    point, low, high = (fixed(value[k], digits) for k in ("value", "low", "high"))
    return f"{point} [{low}, {high}]"


def games_final(spec: str) -> list[str]:
    """A games report's final table: per game and config the last-k return, that return over
    the game's published reference, CPU seconds per run and env steps per CPU second."""
    s = summary(spec)
    final = {r["config"]: r for r in s["final"]}
    cost = {r["config"]: r for r in s["compute"]}
    titles = [
        "game",
        "config",
        "trials",
        f"return, last {s['last_k']} episodes",
        "/ published DQN",
        "CPU seconds per run",
        "env steps per CPU second",
    ]
    lines = header(titles, "llrrrrr")
    for game in s["games"]:
        prefix = f"{game['name']}."
        names = [n for n in final if n.startswith(prefix) and final[n]["last_k"] is not None]
        best = max(final[name]["last_k"]["mean"] for name in names)
        for name in names:
            f, c = final[name], cost[name]
            last = f["last_k"]
            share = last["mean"] / game["reference"] if game.get("reference") else None
            cpu = c["cpu_seconds"]["mean"]
            cells = [
                game["label"] or game["name"],
                name[len(prefix) :],
                str(f["trials"]),
                bold(pm(last, 2), last["mean"] >= best),
                "" if share is None else fixed(share, 2),
                fixed(cpu, 0),
                fixed(s["steps"] / cpu, 0) if cpu else "",
            ]
            lines.append(row(cells))
    return lines


def games_aggregate(spec: str) -> list[str]:
    """A games report's rliable aggregates over games of the normalised last-k returns."""
    s = summary(spec)
    lines = header(["config", "runs", "IQM [95% CI]", "mean [95% CI]", "median [95% CI]"], "lrrrr")
    for config, a in s["aggregate"].items():
        cells = [config, str(a["runs"])] + [_interval(a[k], 2) for k in ("IQM", "mean", "median")]
        lines.append(row(cells))
    return lines
