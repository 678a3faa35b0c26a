"""``geql report``: a results folder in; ``report.md``, ``summary.json`` and the figures out.

Built in parts, each typed: :mod:`~geql.experiments.report.load` reads and verifies the folder
(a :class:`LoadedRun`), :mod:`~geql.experiments.report.compute` makes every number the report
shows (a :class:`~geql.experiments.report.compute.ReportData`),
:mod:`~geql.experiments.report.figures` draws the PNGs, :mod:`~geql.experiments.report.sections`
renders each section (with :mod:`~geql.experiments.report.markdown`), and
:mod:`~geql.experiments.report.summary` puts the report's numbers into ``summary.json``, and
:mod:`~geql.experiments.report.write` writes the report and the reproduction's index.
"""

from geql.experiments.report.figures import FIGURE, PROFILE_FIGURE, WALLCLOCK_FIGURE
from geql.experiments.report.load import ConfigResults, LoadedRun, load_run
from geql.experiments.report.summary import SUMMARY, validate_summary
from geql.experiments.report.write import (
    INDEX_TITLE,
    REPORT,
    ReportSummary,
    check_index_path,
    write_index,
    write_report,
)

__all__ = [
    "FIGURE",
    "INDEX_TITLE",
    "PROFILE_FIGURE",
    "REPORT",
    "SUMMARY",
    "WALLCLOCK_FIGURE",
    "ConfigResults",
    "LoadedRun",
    "ReportSummary",
    "check_index_path",
    "load_run",
    "validate_summary",
    "write_index",
    "write_report",
]
