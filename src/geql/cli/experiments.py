"""``geql run | report | reproduce | list``: the paper's figures from one command."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from geql.api import choose
from geql.cli.help import with_examples
from geql.cli.types import bounded_int, positive_int
from geql.errors import ConfigError
from geql.experiments.backends import make_backend
from geql.experiments.report import check_index_path, write_index, write_report
from geql.experiments.runner import RunPlan, check_runnable, make_plan, run_experiment
from geql.experiments.specs import SCALES, available_specs, check_env_registered, load_spec

# Far more than any machine's cores; a cluster of more CPUs runs Ray tasks, not local processes.
MAX_WORKERS = 1024

# A bare `geql run SPEC` / `geql reproduce` is the cheap run; the paper's counts, hours for the
# visual specs, are asked for by name (--scale paper).
DEFAULT_SCALE = "quick"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``run``, ``report``, ``reproduce`` and ``list`` to the ``geql`` parser."""
    run = subparsers.add_parser(
        "run",
        help=f"run one experiment spec (default --scale {DEFAULT_SCALE}; skips finished trials)",
        description="Run one experiment spec's trials into a results folder, resumably: the "
        "trials already there are skipped.",
        **with_examples(
            "geql run nchain --trials 10             # quick scale, 10 trials a config",
            "geql run nchain --scale paper --dry-run # what the paper's scale runs, and where",
            "geql run blackjack --scale paper --workers 4",
            "geql run visual-grid-deep --scale paper # it has the paper's scale only",
        ),
    )
    run.add_argument("spec", help="a spec name (see `geql list`) or a path to a spec .toml")
    _add_run_options(run)
    run.set_defaults(handler=_run)

    report = subparsers.add_parser(
        "report",
        help="write report.md and the figure of a run",
        description="Write a results folder's report.md (tables, claims) and its figure.",
        **with_examples("geql report results/nchain-quick   # after `geql run nchain`"),
    )
    report.add_argument(
        "run_dir",
        metavar="DIR",
        help="a results folder, e.g. results/nchain-quick (the quick scale's)",
    )
    report.set_defaults(handler=_report)

    reproduce = subparsers.add_parser(
        "reproduce",
        help=f"run and report every spec that has the scale (default --scale {DEFAULT_SCALE}), "
        "with an index",
        description="Run every shipped spec that has the scale, write each one's report and "
        "an index (README.md) in the results root.",
        **with_examples(
            "geql reproduce                            # every figure, small: the quick scale",
            "geql reproduce --scale paper --workers 8  # the paper's trial and episode counts",
        ),
    )
    _add_run_options(reproduce)
    reproduce.set_defaults(handler=_reproduce)

    listing = subparsers.add_parser(
        "list",
        help="show the experiment specs",
        description="Show each shipped spec: its env, its scales and its configs.",
        **with_examples("geql list"),
    )
    listing.set_defaults(handler=_list)


def _add_run_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--scale",
        choices=SCALES,
        default=DEFAULT_SCALE,
        help=f"quick (fewer trials and episodes) or paper (the paper's trial and episode counts, "
        f"many times longer); default: {DEFAULT_SCALE}. `geql list` shows each spec's scales",
    )
    parser.add_argument(
        "--trials", type=bounded_int(1, 1_000_000), help="trials per config (overrides the scale)"
    )
    parser.add_argument(
        "--episodes", type=positive_int, help="episodes per trial (overrides the scale)"
    )
    parser.add_argument(
        "--steps",
        type=bounded_int(1, 10_000_000_000),
        help="env steps per trial, however many episodes they take (overrides the scale)",
    )
    parser.add_argument("--backend", choices=("local", "ray"), default="local")
    parser.add_argument(
        "--workers",
        type=bounded_int(1, MAX_WORKERS),
        help=f"worker processes / Ray CPUs (default: all cores; at most {MAX_WORKERS})",
    )
    parser.add_argument("--ray-address", help="attach to this Ray cluster (with --backend ray)")
    parser.add_argument("--out", default="results", help="results root (default: results/)")
    parser.add_argument(
        "--force",
        action="store_true",
        help="move results of a different spec hash aside and start over",
    )
    parser.add_argument(
        "--retries", type=bounded_int(0, 100), default=2, help="retries of a failed trial"
    )
    parser.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="a progress bar over the trials (default: shown on a terminal, not when piped)",
    )
    parser.add_argument(
        "--dry-run",
        action="store_true",
        help="check the arguments and print what would run (specs, configs, trials, episodes, "
        "results folders), then stop: nothing is run or written",
    )
    parser.add_argument(
        "--tensorboard",
        metavar="DIR",
        help="log every trial's episodes to TensorBoard under DIR/<run>/<config>/trial-<n>",
    )


def _plan(spec_name: str, args: argparse.Namespace) -> RunPlan:
    """The run ``args`` ask for, refused in one line if the spec has no such scale."""
    spec = load_spec(spec_name)
    if args.scale not in spec.scales:
        given = "" if args.scale != DEFAULT_SCALE else " (the default)"
        raise ConfigError(
            f"spec {spec.name!r} has no {args.scale} scale{given}; give --scale "
            + " or --scale ".join(sorted(spec.scales))
        )
    return make_plan(spec, args.scale, args.trials, args.episodes, args.steps)


def _describe(plan: RunPlan, run_dir: Path) -> str:
    """One line for ``--dry-run``: what the plan would run and where its results would go."""
    configs = len(plan.spec.configs)
    return (
        f"{plan.spec.name} at {plan.scale} scale: {configs} configs x {plan.trials:,} trials x "
        f"{plan.budget} ({configs * plan.trials:,} trials) -> {run_dir}"
    )


def _run_one(spec_name: str, args: argparse.Namespace, backend) -> int:
    plan = _plan(spec_name, args)
    run_dir = Path(args.out) / plan.folder_name
    summary = run_experiment(
        plan,
        run_dir,
        backend,
        retries=args.retries,
        progress=args.progress,
        force=args.force,
        tensorboard=args.tensorboard,
    )
    if summary.backup is not None:
        print(f"moved the old results aside to {summary.backup}")
    if summary.manifest_restored:
        what = " and ".join(dict.fromkeys(summary.manifest_restored))
        print(
            f"geql: warning: {run_dir / 'manifest.json'} was {what} while the run ran "
            f"({len(summary.manifest_restored)} time(s)); rewrote it from the run's own record",
            file=sys.stderr,
        )
    print(
        f"{plan.spec.name}: {summary.completed} trial(s) run, {summary.skipped} already done, "
        f"{summary.corrupt} corrupt file(s) recomputed, {len(summary.failed)} failed "
        f"({summary.seconds:.1f} s, {summary.tasks} task(s)) -> {run_dir}"
    )
    if len(summary.environments) > 1:
        print(
            f"note: this run's trials were computed under {len(summary.environments)} software "
            "environments (a resume after an upgrade, or unlike machines); the report's header "
            "lists them, and boosted trees can turn last-bit differences into other runs",
            file=sys.stderr,
        )
    for failure in summary.failed:
        last = str(failure["error"]).strip().splitlines()[-1:] or [""]
        print(
            f"  FAILED {failure['config']} trial {failure['trial']} after "
            f"{failure['attempts']} attempt(s): {last[0]}",
            file=sys.stderr,
        )
    return 1 if summary.failed else 0


def _backend(args: argparse.Namespace):
    return make_backend(args.backend, args.workers, args.ray_address)


def _check_out_folder(out: str) -> None:
    """A one-line ConfigError, before any work, if ``--out`` (or a folder above it) is a file."""
    path = Path(out)
    for folder in (path, *path.parents):
        if folder.exists() or folder.is_symlink():
            if not folder.is_dir():
                what = "is" if folder == path else f"is inside {folder}, which is"
                raise ConfigError(f"--out {out} {what} a file, not a folder; give a folder")
            return


def _run(args: argparse.Namespace) -> int:
    _check_out_folder(args.out)
    plan = _plan(args.spec, args)  # a wrong name or scale fails before a pool or Ray is started
    if args.dry_run:
        check_runnable(plan.spec)
        print(f"{_describe(plan, Path(args.out) / plan.folder_name)}; dry run: nothing run")
        return 0
    backend = _backend(args)
    try:
        return _run_one(args.spec, args, backend)
    finally:
        backend.close()


def _report(args: argparse.Namespace) -> int:
    summary = write_report(args.run_dir)
    for warning in summary.warnings:
        print(f"geql: warning: {args.run_dir}: {warning}", file=sys.stderr)
    held = sum(c.holds is True for c in summary.claims)
    print(
        f"{summary.report_path}: {summary.trials_loaded}/{summary.trials_expected} trials, "
        f"{held}/{len(summary.claims)} claims hold"
    )
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    _check_out_folder(args.out)
    index = check_index_path(args.out)  # before any run: never replace a README geql did not write
    if args.dry_run:
        return _reproduce_dry_run(args, index)
    status = 0
    summaries = []
    backend = _backend(args)
    try:
        for name in available_specs():
            skip = _reproduce_skip(load_spec(name), args.scale)
            if skip:
                print(f"{name}: skipped ({skip})")
                continue
            status = max(status, _run_one(name, args, backend))
            plan = _plan(name, args)
            summaries.append(write_report(Path(args.out) / plan.folder_name))
    finally:
        backend.close()
    index = write_index(args.out, summaries)
    for s in summaries:
        held = sum(c.holds is True for c in s.claims)
        print(f"{s.report_path}: {held}/{len(s.claims)} claims hold")
        for warning in s.warnings:
            print(f"geql: warning: {s.run_dir}: {warning}", file=sys.stderr)
    print(f"index: {index}")
    return status


def _reproduce_dry_run(args: argparse.Namespace, index: Path) -> int:
    """What ``geql reproduce`` would run, one line a spec, and nothing run or written."""
    for name in available_specs():
        skip = _reproduce_skip(load_spec(name), args.scale)
        if skip:
            print(f"{name}: would be skipped ({skip})")
            continue
        plan = _plan(name, args)
        check_runnable(plan.spec)
        print(_describe(plan, Path(args.out) / plan.folder_name))
    print(f"index: {index}; dry run: nothing run")
    return 0


def _reproduce_skip(spec, scale: str) -> str:
    """Why ``reproduce`` leaves ``spec`` out at ``scale`` ("" if it runs it)."""
    if scale not in spec.scales:
        return f"it has no {scale} scale; it runs at {', '.join(sorted(spec.scales))} scale"
    try:
        check_env_registered(spec)  # an env of an extra not installed (MinAtar)
    except ConfigError as error:
        return str(error)
    for config in spec.configs:
        try:
            choose(
                config.approximator, config.exploration, spec.featurizer
            ).agent.check_requirements()
        except ConfigError as error:
            return str(error)
    return ""


def _list(args: argparse.Namespace) -> int:
    for name in available_specs():
        spec = load_spec(name)
        scales = ", ".join(
            f"{k}: {v.trials} trials x "
            + (f"{v.episodes} episodes" if v.steps is None else f"{v.steps:,} env steps")
            for k, v in spec.scales.items()
        )
        envs = spec.env_id or f"{len(spec.games)} games"
        print(f"{name:<20} {spec.title} [{envs}] ({scales})")
        print(f"{'':<20} configs: {', '.join(c.name for c in spec.configs)}")
    return 0
