"""``geql report``: a results folder in, ``report.md`` and the figure PNGs beside it out.

Built in parts, each typed: :mod:`~geql.experiments.report.load` reads and verifies the folder
(a :class:`LoadedRun`), :mod:`~geql.experiments.report.compute` makes every number the report
shows (a :class:`~geql.experiments.report.compute.ReportData`),
:mod:`~geql.experiments.report.figures` draws the PNGs, :mod:`~geql.experiments.report.sections`
renders each section (with :mod:`~geql.experiments.report.markdown`), and
:mod:`~geql.experiments.report.write` writes the report and the reproduction's index.
"""

from geql.experiments.report.figures import FIGURE, PROFILE_FIGURE, WALLCLOCK_FIGURE
from geql.experiments.report.load import ConfigResults, LoadedRun, load_run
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
    "WALLCLOCK_FIGURE",
    "ConfigResults",
    "LoadedRun",
    "ReportSummary",
    "check_index_path",
    "load_run",
    "write_index",
    "write_report",
]
