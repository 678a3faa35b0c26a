"""One of the paper's figures reproduced through the experiments API: n-Chain (section 4.2).

Run ``python examples/reproduce_figure.py`` (the spec's quick scale, about a minute;
``--small`` for a smoke run of 6 trials). This is what ``geql reproduce`` does for every
figure: the spec (a TOML file shipped with geql) names the env, the configurations, the scales
and the paper's claims; the runner plays every trial into a resumable results folder, and the
report (``report.md`` with its figures) tests each claim on the trials. Run it again and the
finished trials are kept.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from geql.experiments.backends import make_backend
from geql.experiments.report import write_report
from geql.experiments.runner import make_plan, run_experiment
from geql.experiments.specs import load_spec


def main() -> None:
    """Run the n-Chain spec into a results folder and write its report."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--small", action="store_true", help="6 trials per configuration")
    parser.add_argument("--out", help="results root (default: a new temporary folder)")
    parser.add_argument("--workers", type=int, default=1, help="worker processes")
    args = parser.parse_args()

    spec = load_spec("nchain")
    plan = make_plan(spec, "quick", trials=6 if args.small else None)
    root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="geql-example-"))
    run_dir = root / plan.folder_name
    print(
        f"{spec.title}: {len(spec.configs)} configurations x {plan.trials} trials "
        f"x {plan.episodes} episodes -> {run_dir}"
    )
    summary = run_experiment(plan, run_dir, make_backend("local", args.workers), progress=False)
    print(f"{summary.completed} trial(s) run, {summary.skipped} already done")

    report = write_report(run_dir)
    for claim in report.claims:
        print(f"  [{claim.verdict}] {claim.claim.text} ({claim.measured})")
    print(f"report: {report.report_path}")


if __name__ == "__main__":
    main()
