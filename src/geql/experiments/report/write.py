"""Writing the reports: one run's ``report.md`` and figures, and the reproduction's index."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from geql.atomic import atomic_write_bytes
from geql.errors import ConfigError
from geql.experiments.claims import ClaimResult
from geql.experiments.report.compute import compute
from geql.experiments.report.figures import draw_figures
from geql.experiments.report.load import load_run
from geql.experiments.report.markdown import document, section, table
from geql.experiments.report.sections import render
from geql.experiments.report.summary import SUMMARY, summarize, summary_bytes

REPORT = "report.md"
INDEX_HEADING = "geql reproduction"
INDEX_TITLE = f"# {INDEX_HEADING}"


@dataclass
class ReportSummary:
    """What ``write_report`` produced, for the reproduce index."""

    run_dir: Path
    report_path: Path
    figure_path: Path | None
    title: str
    scale: str
    trials_loaded: int
    trials_expected: int
    claims: list[ClaimResult]
    failures: int
    # One line each on what the user should know beside the counts (mismatched trial files).
    warnings: list[str] = field(default_factory=list)


def write_report(run_dir: str | Path) -> ReportSummary:
    """Write ``report.md``, ``summary.json`` and the figures into ``run_dir``.

    ``summary.json`` holds the report's tables as numbers (see
    :mod:`geql.experiments.report.summary`), for the scripts that build the docs' tables.
    """
    run = load_run(run_dir)
    run_dir = Path(run_dir)
    data = compute(run)
    figures = draw_figures(run.spec, data, run_dir)
    written = time.strftime("%Y-%m-%d %H:%M:%S")
    text = render(run, data, figures, written=written)
    atomic_write_bytes(run_dir / SUMMARY, summary_bytes(summarize(run, data, written)))
    atomic_write_bytes(run_dir / REPORT, text.encode())
    return ReportSummary(
        run_dir,
        run_dir / REPORT,
        figures.running_average,
        run.spec.title,
        run.manifest.scale,
        sum(len(r.trials) for r in run.results.values()),
        run.manifest.trials * len(run.spec.configs),
        data.claims,
        len(run.failures),
        [w for w in [run.mismatch_warning()] if w],
    )


def check_index_path(out_dir: str | Path) -> Path:
    """Where the index goes; refuse (before any work) to replace a README geql did not write."""
    path = Path(out_dir) / "README.md"
    if path.is_dir():
        raise ConfigError(f"{path} is a directory; the reproduction index is written there")
    if path.exists():
        try:
            first = path.read_text(encoding="utf-8", errors="replace").split("\n", 1)[0]
        except OSError as error:
            raise ConfigError(f"cannot read {path}: {error}") from error
        if first.strip() != INDEX_TITLE:
            raise ConfigError(
                f"{path} exists and is not a geql reproduction index; choose another --out"
            )
    return path


def _index_row(out_dir: Path, s: ReportSummary) -> list[str]:
    held = sum(c.holds is True for c in s.claims)
    rel = (
        s.report_path.relative_to(out_dir)
        if s.report_path.is_relative_to(out_dir)
        else s.report_path
    )
    return [
        s.title,
        s.scale,
        f"{s.trials_loaded}/{s.trials_expected}",
        f"{held}/{len(s.claims)}",
        str(s.failures),
        f"[{rel}]({rel})",
    ]


def write_index(out_dir: str | Path, summaries: list[ReportSummary]) -> Path:
    """``README.md`` in ``out_dir`` linking every report with its claims' verdicts."""
    out_dir = Path(out_dir)
    header = ["figure", "scale", "trials", "claims holding", "failures", "report"]
    rows = [_index_row(out_dir, s) for s in summaries]
    sections = [section(INDEX_HEADING, table(header, "llrrrl", rows), level=1)]
    for s in summaries:
        verdicts = [f"- {c.verdict}: {c.claim.text}" for c in s.claims] or ["- no claims"]
        sections.append(section(f"{s.title} ({s.scale})", verdicts))
    path = check_index_path(out_dir)
    atomic_write_bytes(path, document(sections).encode())
    return path
