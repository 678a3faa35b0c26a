"""``summary.json``: a report's numbers in a form a script can read, written beside report.md.

The docs' result tables are generated from these files (``scripts/docs_tables.py``), so a table
in the docs cannot drift from the run it reports. The schema is shared with the summaries of the
committed reports under ``docs/results``, which were parsed from their report.md (the trials
behind them were not kept): ``validate_summary`` checks both.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from typing import Any

from geql.experiments.claims import ClaimResult
from geql.experiments.report.compute import MeanAndError, ReportData
from geql.experiments.report.load import LoadedRun
from geql.experiments.specs import ClaimSpec

SUMMARY = "summary.json"
SCHEMA = "geql-report-summary/1"

# The keys of each part, so a converted summary and a written one can be checked alike.
PROVENANCE_KEYS = ("source", "spec_hash", "scale", "geql_version", "written", "root_seed")
FINAL_KEYS = ("config", "preset", "trials", "whole_run", "last_k")
GREEDY_KEYS = ("config", "trials", "greedy", "paper")
COMPUTE_KEYS = ("config", "trials", "seconds", "cpu_seconds", "steps_per_second", "model_mb")
CLAIM_KEYS = ("id", "text", "test", "measured", "verdict")
TOP_KEYS = (
    "schema",
    "name",
    "title",
    "env_id",
    "trials",
    "episodes",
    "last_k",
    "provenance",
    "final",
    "greedy",
    "compute",
    "claims",
)
# After those, only in summaries of specs that use them: the step budget, the games axis and
# the aggregates over games.
OPTIONAL_KEYS = ("steps", "games", "aggregate")


def claim_test(c: ClaimSpec) -> str:
    """What the claim's verdict is decided by, in words (the report's "test" column)."""
    if c.kind == "greater":
        return f"A > B, Welch p < {c.alpha} ({c.metric})"
    if c.kind == "no_difference":
        return f"Welch p >= {c.alpha} ({c.metric})"
    if c.kind == "learns":
        if c.from_episode:
            return f"last-k > the k from episode {c.from_episode + 1}, paired p < {c.alpha}"
        return f"last-k > first-k, paired p < {c.alpha}"
    return f"mean > 0, one-sample t-test p < {c.alpha} ({c.metric})"  # "positive"


def _me(value: MeanAndError | None) -> dict[str, float] | None:
    return None if value is None else {"mean": value.mean, "stderr": value.stderr}


def _claim(r: ClaimResult) -> dict[str, Any]:
    return {
        "id": r.claim.id,
        "text": r.claim.text,
        "test": claim_test(r.claim),
        "measured": r.measured,
        "verdict": r.verdict,
    }


def summarize(run: LoadedRun, data: ReportData, written: str) -> dict[str, Any]:
    """The summary of ``run``: final performance, greedy returns, compute, claims, provenance."""
    spec, manifest = run.spec, run.manifest
    # The preset each config ran; None for Stable-Baselines3's agents, which take no preset.
    presets = {
        c.name: None
        if c.approximator.startswith("sb3")
        else c.agent_kwargs.get("preset", spec.agent_kwargs.get("preset"))
        for c in spec.configs
    }
    return {
        "schema": SCHEMA,
        "name": spec.name,
        "title": spec.title,
        "env_id": spec.env_id,
        "trials": manifest.trials,
        "episodes": manifest.episodes,
        "last_k": min(spec.last_k, manifest.episodes or spec.last_k),
        "provenance": {
            "source": "geql report, from the run's trial files",
            "spec_hash": manifest.spec_hash,
            "scale": manifest.scale,
            "geql_version": manifest.geql_version,
            "written": written,
            "root_seed": manifest.root_seed,
        },
        "final": [
            {
                "config": row.config,
                "preset": presets.get(row.config),
                "trials": row.trials,
                "whole_run": _me(row.whole_run),
                "last_k": _me(row.last_k),
            }
            for row in data.final
        ],
        "greedy": [
            {"config": g.config, "trials": g.trials, "greedy": _me(g.greedy), "paper": g.paper}
            for g in data.greedy
        ],
        "compute": [
            {
                "config": c.config,
                "trials": c.trials,
                "seconds": _me(c.seconds),
                "cpu_seconds": _me(c.cpu_seconds),
                "steps_per_second": c.steps_per_second,
                "model_mb": c.model_megabytes,
            }
            for c in data.compute
        ],
        "claims": [_claim(r) for r in data.claims],
        **({"steps": manifest.steps} if manifest.steps is not None else {}),
        **(
            {"games": [asdict(g) for g in spec.games], "aggregate": _aggregate(data)}
            if spec.games
            else {}
        ),
    }


def _aggregate(data: ReportData) -> dict[str, Any]:
    """Per config: runs per game and each aggregate over games as value, low, high."""
    return {
        name: {"runs": len(data.normalised[name])}
        | {what: asdict(interval) for what, interval in values.items()}
        for name, values in data.aggregates.items()
    }


def summary_bytes(summary: dict[str, Any]) -> bytes:
    """The file's text: sorted by nothing, indented, one trailing newline (diffs stay small)."""
    return (json.dumps(summary, indent=2, ensure_ascii=False, allow_nan=False) + "\n").encode()


def validate_summary(summary: Any) -> list[str]:
    """What is wrong with ``summary`` against the schema (an empty list: nothing)."""
    if not isinstance(summary, dict):
        return ["not a JSON object"]
    problems = []
    if summary.get("schema") != SCHEMA:
        problems.append(f"schema is {summary.get('schema')!r}, not {SCHEMA!r}")
    head, rest = tuple(summary)[: len(TOP_KEYS)], tuple(summary)[len(TOP_KEYS) :]
    if head != TOP_KEYS or not set(rest) <= set(OPTIONAL_KEYS):
        problems.append(
            f"top-level keys {list(summary)} are not {list(TOP_KEYS)} "
            f"(then optionally {list(OPTIONAL_KEYS)})"
        )
    parts = (
        ("provenance", PROVENANCE_KEYS),
        ("final", FINAL_KEYS),
        ("greedy", GREEDY_KEYS),
        ("compute", COMPUTE_KEYS),
        ("claims", CLAIM_KEYS),
    )
    for part, keys in parts:
        value = summary.get(part)
        rows = [value] if part == "provenance" else value
        if not isinstance(rows, list):
            problems.append(f"{part} is not a list")
            continue
        for row in rows:
            if not isinstance(row, dict) or tuple(row) != keys:
                problems.append(f"{part}: {row!r} does not have the keys {list(keys)}")
    return problems
