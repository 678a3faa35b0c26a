"""What every table shares: the result files' paths and readers, and the cell formats."""

from __future__ import annotations

import json
import math
from decimal import ROUND_HALF_UP, Decimal
from functools import cache
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "docs" / "results"
DATA = ROOT / "docs" / "data"


@cache
def read_json(path: Path) -> Any:
    return json.loads(path.read_text(encoding="utf-8"))


def summary(spec: str) -> dict[str, Any]:
    """A report's ``summary.json``."""
    return read_json(RESULTS / spec / "summary.json")


def compare_run(name: str) -> dict[str, Any]:
    """One run of ``benchmarks/compare_sb3.py --json``."""
    return read_json(DATA / "compare_sb3" / f"{name}.json")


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
