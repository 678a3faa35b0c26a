"""``geql report``: a results folder in, ``report.md`` and the figure PNG beside it out.

The report reads only the folder: the spec (claims and styles included) comes from its
``manifest.json``, every trial file is verified before it is used (a bad one is moved aside as
``*.corrupt`` and counted as missing), and failed or missing trials are listed, never hidden.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from geql.atomic import atomic_write_bytes
from geql.errors import ConfigError, CorruptFileError, GeqlError
from geql.experiments.claims import ClaimResult, evaluate_claims
from geql.experiments.layout import CPU_TIME_COLUMN, GREEDY_COLUMN, MODEL_BYTES_COLUMN
from geql.experiments.plots import (
    plot_performance_profile,
    plot_running_average,
    plot_step_profile,
    style_for,
)
from geql.experiments.provenance import tally
from geql.experiments.robust import robust_stats
from geql.experiments.specs import ExperimentSpec, spec_from_dict
from geql.experiments.stats import (
    TrialMetrics,
    mean_and_stderr,
    pairwise_tests,
    running_average,
    step_profile,
    trial_metrics,
    welch_test,
)
from geql.experiments.store import MANIFEST, ResultStore, TrialMismatch

FIGURE = "running-average.png"
PROFILE_FIGURE = "performance-profile.png"
WALLCLOCK_FIGURE = "running-average-wallclock.png"
REPORT = "report.md"


@dataclass
class ConfigResults:
    """The verified trials of one config: their indices and a (trials, episodes) return matrix."""

    name: str
    trials: list[int]
    returns: np.ndarray
    extras: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass
class LoadedRun:
    """A results folder read back: manifest, spec, per-config results and what is absent."""

    manifest: dict[str, Any]
    spec: ExperimentSpec
    results: dict[str, ConfigResults]
    missing: dict[str, list[int]]
    corrupt: list[str]
    failures: list[dict[str, Any]]
    # Each software environment the loaded trials were computed under (provenance.describe,
    # or None for trials written before geql recorded it) and how many trials it computed.
    environments: dict[str | None, int] = field(default_factory=dict)
    # Well-formed trial files that do not fit the manifest, left in place and not counted:
    # why (the first reason of each) -> how many; and files of configs or trial indices the
    # manifest does not list. Both usually mean the manifest changed after the trials.
    mismatched: dict[str, int] = field(default_factory=dict)
    unlisted: list[str] = field(default_factory=list)

    def mismatch_warning(self) -> str | None:
        """One line on the trial files that do not fit the manifest, or ``None``."""
        count = sum(self.mismatched.values()) + len(self.unlisted)
        if not count:
            return None
        reasons = [f"{n} because {why}" for why, n in self.mismatched.items()]
        if self.unlisted:
            reasons.append(f"{len(self.unlisted)} of a config or trial index it does not list")
        return (
            f"{count} trial file(s) do not match {MANIFEST} and are not counted "
            f"({'; '.join(reasons)}); was the manifest changed after they were written?"
        )


def _check_manifest(path: Path, manifest: Any) -> None:
    """A CorruptFileError unless the manifest has the shape the report reads."""
    ok = (
        isinstance(manifest, dict)
        and isinstance(manifest.get("spec"), dict)
        and isinstance(manifest.get("spec_hash"), str)
        and isinstance(manifest.get("scale"), str)
        and all(
            isinstance(manifest.get(k), int) and not isinstance(manifest.get(k), bool)
            for k in ("trials", "episodes")
        )
        and 1 <= manifest["trials"] <= 1_000_000
        and 1 <= manifest["episodes"] <= 100_000_000
    )
    if not ok:
        raise CorruptFileError(f"{path} is not a valid geql manifest")


def _read_spec(path: Path, manifest: dict[str, Any]) -> ExperimentSpec:
    """The spec a manifest records, checked as a spec file is.

    Component names are looked up in geql's registry, never imported. The env id is only
    printed: the report never makes the env, so an id such as ``"module:Env-v0"`` (which
    ``gym.make`` would import) from a crafted folder runs no code here, while a spec of the
    user's own that registers its env that way still gets its report.
    """
    try:
        return spec_from_dict(manifest["spec"])
    except ConfigError as error:
        raise CorruptFileError(f"{path} holds an invalid spec: {error}") from error


def load_run(run_dir: str | Path) -> LoadedRun:
    """Read and verify every trial the manifest promises."""
    store = ResultStore(run_dir)
    if not store.run_dir.is_dir():
        raise GeqlError(f"{store.run_dir} is not a results folder")
    try:
        manifest = store.read_manifest()
    except CorruptFileError as error:
        raise CorruptFileError(f"{error}; {_NO_MANIFEST_HINT}") from error
    if manifest is None:
        raise CorruptFileError(
            f"{store.manifest_path} is missing: not a results folder; {_NO_MANIFEST_HINT}"
        )
    _check_manifest(store.manifest_path, manifest)
    spec = _read_spec(store.manifest_path, manifest)
    episodes, spec_hash = manifest["episodes"], manifest["spec_hash"]
    results, missing, corrupt = {}, {}, []
    mismatched: dict[str, int] = {}
    environments: dict[str | None, int] = {}
    for config in spec.configs:
        trials, rows, extras = [], [], {}
        for trial in range(manifest["trials"]):
            try:
                columns, identity = store.read_trial_record(config.name, trial, episodes, spec_hash)
            except FileNotFoundError:
                missing.setdefault(config.name, []).append(trial)
                continue
            except TrialMismatch as error:  # not damaged: left in place, counted, warned about
                why = error.problems[0]
                mismatched[why] = mismatched.get(why, 0) + 1
                missing.setdefault(config.name, []).append(trial)
                continue
            except CorruptFileError:
                corrupt.append(str(store.quarantine(config.name, trial)))
                missing.setdefault(config.name, []).append(trial)
                continue
            trials.append(trial)
            rows.append(columns["return"])
            tally(environments, identity.get("environment"))
            for name, values in columns.items():
                if name != "return":  # length and wall_time feed the compute table
                    extras.setdefault(name, []).append(values)
        returns = np.stack(rows) if rows else np.zeros((0, episodes))
        stacked = {k: np.stack(v) for k, v in extras.items() if len(v) == len(rows)}
        results[config.name] = ConfigResults(config.name, trials, returns, stacked)
    failures = store.read_failures()
    listed = {store.trial_path(c.name, t) for c in spec.configs for t in range(manifest["trials"])}
    unlisted = [str(p) for p in store.trial_files() if p not in listed]
    return LoadedRun(
        manifest, spec, results, missing, corrupt, failures, environments, mismatched, unlisted
    )


# What the report can suggest: it has no options, so the fix is a run (or a backup).
_NO_MANIFEST_HINT = (
    "`geql report` needs the manifest.json that `geql run` writes: restore it, or run the spec "
    "again (`geql run SPEC --force` moves this folder aside and starts over)"
)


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


def _greedy_section(spec: ExperimentSpec, present: dict[str, Any]) -> str:
    """The greedy policies after the run, beside the paper's numbers.

    Mean +- standard error over trials; empty unless the spec evaluates them (``greedy_episodes``).
    """
    if not spec.greedy_episodes:
        return ""
    lines = [
        "",
        "## The greedy policy after the run",
        "",
        f"Each trial's greedy policy (argmax Q, no exploration) played {spec.greedy_episodes} "
        "fresh episode(s) after its last training episode; mean +- one standard error over "
        "trials.",
        "",
        "| config | trials | greedy return | the paper |",
        "|---|---:|---:|---:|",
    ]
    for config in spec.configs:
        result = present.get(config.name)
        if result is None or GREEDY_COLUMN not in result.extras:
            continue
        values = np.asarray(result.extras[GREEDY_COLUMN], dtype=np.float64)[:, -1]
        mean, stderr = mean_and_stderr(values[:, None])
        paper = spec.paper_greedy.get(config.name)
        paper_text = f"{paper:g}" if paper is not None else ""
        lines.append(
            f"| {config.name} | {len(values)} | {mean[0]:.2f} +- {stderr[0]:.2f} | {paper_text} |"
        )
    return "\n".join(lines) + "\n"


def _compute_section(spec: ExperimentSpec, present: dict[str, Any], run_dir: Path) -> str:
    """Wall and CPU time per trial and env steps per second for every config.

    With the spec's ``compute``, also the saved model's size and the returns against wall-clock
    time.
    """
    if not present:
        return ""
    lines = [
        "",
        "## Compute",
        "",
        "Training wall time per trial (each trial on one core, one thread), the CPU time its "
        "process spent (which leaves out time spent waiting for a core while other jobs ran; "
        "n/a for results written before it was recorded), env steps per second of wall time "
        "over all its episodes"
        + (", and the size of its saved model" if spec.compute else "")
        + "; mean +- one standard error over trials.",
        "",
        "| config | trials | seconds per trial | CPU seconds per trial | env steps/s |"
        + (" model on disk |" if spec.compute else ""),
        "|---|---:|---:|---:|---:|" + ("---:|" if spec.compute else ""),
    ]
    clocks = {}
    for config in spec.configs:
        result = present.get(config.name)
        if result is None:
            continue
        wall = np.asarray(result.extras["wall_time"], dtype=np.float64)
        lengths = np.asarray(result.extras["length"], dtype=np.float64)
        seconds, seconds_se = mean_and_stderr(wall.sum(axis=1, keepdims=True))
        rate = lengths.sum() / max(wall.sum(), 1e-12)
        clocks[config.name] = wall.cumsum(axis=1).mean(axis=0)
        row = f"| {config.name} | {len(wall)} | {seconds[0]:.3g} +- {seconds_se[0]:.2g} "
        row += f"| {_cpu_seconds(result.extras.get(CPU_TIME_COLUMN))} | {rate:,.0f} |"
        if spec.compute and MODEL_BYTES_COLUMN in result.extras:
            size = np.asarray(result.extras[MODEL_BYTES_COLUMN], dtype=np.float64)[:, -1]
            row += f" {size.mean() / 1e6:.2f} MB |"
        elif spec.compute:
            row += " n/a |"
        lines.append(row)
    if spec.compute:
        curves = {n: mean_and_stderr(running_average(r.returns)) for n, r in present.items()}
        styles = {c.name: style_for(c) for c in spec.configs}
        figure = plot_running_average(
            curves, styles, run_dir / WALLCLOCK_FIGURE, spec.title, spec.ylabel,
            x=clocks, xlabel="Training wall-clock seconds (mean over trials)",
        )  # fmt: skip
        lines += [
            "",
            "The running average against the mean training wall-clock time instead of episodes:",
            "",
            f"![{spec.title} against wall-clock time]({figure.name})",
        ]
    return "\n".join(lines) + "\n"


def _cpu_seconds(cpu: Any) -> str:
    """Mean +- standard error of the trials' CPU seconds, or n/a where any was not recorded."""
    if cpu is None:
        return "n/a"
    per_trial = np.asarray(cpu, dtype=np.float64).sum(axis=1, keepdims=True)
    if not np.isfinite(per_trial).all():
        return "n/a"
    mean, se = mean_and_stderr(per_trial)
    return f"{mean[0]:.3g} +- {se[0]:.2g}"


def _profile_figure(run: LoadedRun, present: dict[str, Any], run_dir: Path) -> Path | None:
    """The spec's per-step profile figure, when the trials hold the per-step values."""
    profile = run.spec.profile
    if profile is None:
        return None
    column = f"step_{profile.key}"
    profiles = {
        name: step_profile(present[name].extras[column], profile.blocks)
        for name in profile.configs
        if name in present and column in present[name].extras
    }
    if not profiles:
        return None
    styles = {c.name: style_for(c) for c in run.spec.configs}
    for name, color in profile.colors.items():
        styles[name] = replace(styles[name], color=color)
    ylabel = profile.ylabel or f"{profile.key} relative to the start"
    title = f"{run.spec.title}: {profile.key} over an episode"
    return plot_step_profile(
        profiles, styles, run_dir / f"{profile.key}-profile.png", title, ylabel
    )


def write_report(run_dir: str | Path) -> ReportSummary:
    """Write ``report.md`` and the running-average PNG into ``run_dir``."""
    run = load_run(run_dir)
    run_dir = Path(run_dir)
    spec, manifest = run.spec, run.manifest
    present = {n: r for n, r in run.results.items() if len(r.trials) > 0}
    metrics = {n: trial_metrics(r.returns, spec.last_k) for n, r in present.items()}
    figure = None
    if present:
        curves = {n: mean_and_stderr(running_average(r.returns)) for n, r in present.items()}
        styles = {c.name: style_for(c) for c in spec.configs}
        figure = plot_running_average(curves, styles, run_dir / FIGURE, spec.title, spec.ylabel)
    claims = evaluate_claims(spec.claims, metrics)
    profile_figure = _profile_figure(run, present, run_dir)
    text = _render(run, metrics, claims, figure) + _greedy_section(run.spec, present)
    text += _compute_section(spec, present, run_dir)
    if profile_figure is not None:
        profile = spec.profile
        text += (
            f"\n## {profile.key.capitalize()} profile\n\n{profile.key} relative to the start of "
            f"the episode at every step, averaged over trials and over each of {profile.blocks} "
            f"parts of the run.\n\n![{profile.key} profile]({profile_figure.name})\n"
        )
    text += _robust_section(spec, metrics, claims, run_dir)
    atomic_write_bytes(run_dir / REPORT, text.encode())
    expected = manifest["trials"] * len(spec.configs)
    loaded = sum(len(r.trials) for r in run.results.values())
    return ReportSummary(
        run_dir,
        run_dir / REPORT,
        figure,
        spec.title,
        manifest["scale"],
        loaded,
        expected,
        claims,
        len(run.failures),
        [w for w in [run.mismatch_warning()] if w],
    )


def _robust_section(
    spec: ExperimentSpec, metrics: dict[str, TrialMetrics], claims: list, run_dir: Path
) -> str:
    """IQMs, probabilities of improvement and the performance profile (rliable)."""
    pairs = []
    for result in claims:
        for pair in result.claim.pairs:
            if tuple(pair) not in pairs:
                pairs.append(tuple(pair))
    stats = robust_stats(metrics, pairs, spec.seed)
    if stats is None:
        return ""
    k = spec.last_k
    lines = [
        "",
        "## Robust aggregate statistics",
        "",
        "Computed with rliable (Agarwal et al. 2021; see docs/experiments.md): the interquartile "
        "mean (IQM) of the per-trial scores with its 95% stratified bootstrap confidence "
        f"interval, over the whole run and over the last {k} episodes.",
        "",
        f"| config | IQM (whole run) | 95% CI | IQM (last {k}) | 95% CI |",
        "|---|---:|---|---:|---|",
    ]
    for config in spec.configs:
        run, last = stats.iqm_run.get(config.name), stats.iqm_last.get(config.name)
        if run is None or last is None:
            continue
        lines.append(
            f"| {config.name} | {_f(run.value)} | [{_f(run.low)}, {_f(run.high)}] "
            f"| {_f(last.value)} | [{_f(last.low)}, {_f(last.high)}] |"
        )
    if stats.improvement:
        lines += [
            "",
            "Probability of improvement P(A > B): the chance that a random trial of A scores "
            "higher than a random trial of B over the whole run (ties count half), for the "
            "pairs the claims compare, with 95% bootstrap intervals.",
            "",
            "| A | B | P(A > B) | 95% CI |",
            "|---|---|---:|---|",
        ]
        for (a, b), value in stats.improvement.items():
            lines.append(
                f"| {a} | {b} | {_f(value.value, 2)} | [{_f(value.low, 2)}, {_f(value.high, 2)}] |"
            )
    styles = {c.name: style_for(c) for c in spec.configs}
    figure = plot_performance_profile(
        stats.taus,
        stats.profiles,
        styles,
        run_dir / PROFILE_FIGURE,
        spec.title,
        "tau (a trial's mean return over the run)",
    )
    lines += [
        "",
        "Performance profile: the fraction of trials whose mean return over the run exceeds "
        "each threshold tau, with 95% bootstrap bands; a curve above another is better at every "
        "threshold.",
        "",
        f"![performance profile]({figure.name})",
        "",
    ]
    return "\n".join(lines)


def _f(value: float, digits: int = 3) -> str:
    return "n/a" if value is None or math.isnan(value) else f"{value:.{digits}f}"


def _p(value: float) -> str:
    if math.isnan(value):
        return "n/a"
    return f"{value:.2e}" if value < 1e-3 else f"{value:.3f}"


def _software_line(environments: dict[str | None, int]) -> str:
    """Under which software and processor the trials ran (several: a resumed or mixed run)."""
    known = {k: n for k, n in environments.items() if k is not None}
    unknown = environments.get(None, 0)
    if not known:
        return "- software: not recorded (trials written before geql recorded it)"
    if len(known) == 1 and not unknown:
        return f"- software: {next(iter(known))}"
    parts = [f"{name} ({n} trials)" for name, n in sorted(known.items(), key=lambda kv: -kv[1])]
    if unknown:
        parts.append(f"not recorded ({unknown} trials)")
    return (
        f"- software: **{len(parts)} environments** (a run resumed or spread over machines; "
        "trees can turn last-bit differences into other runs): " + "; ".join(parts)
    )


def _render(
    run: LoadedRun,
    metrics: dict[str, TrialMetrics],
    claims: list[ClaimResult],
    figure: Path | None,
) -> str:
    spec, manifest = run.spec, run.manifest
    k = min(spec.last_k, manifest["episodes"])
    lines = [
        f"# {spec.title} — reproduction report",
        "",
        spec.description.strip(),
        "",
        f"- scale: `{manifest['scale']}`, {manifest['trials']} trials x "
        f"{manifest['episodes']} episodes per config; env `{spec.env_id}` "
        f"{spec.env_kwargs or ''}",
        f"- spec hash `{manifest['spec_hash'][:16]}`, geql {manifest['geql_version']}, "
        f"root seed {manifest['root_seed']} ({manifest['seeding']})",
        _software_line(run.environments),
        f"- written {time.strftime('%Y-%m-%d %H:%M:%S')}",
        "",
        "## Figure",
        "",
    ]
    if figure is not None:
        lines += [f"![{spec.title}]({figure.name})", ""]
    lines += [
        "Running average per-episode return: for each trial, the value at episode t is the mean "
        "of its returns over episodes 1..t; the curve is the mean over trials and the band is "
        "+-2 standard errors across trials (ddof=1).",
        "",
        "## Final performance",
        "",
        f"Mean over trials (+- standard error) of each trial's mean return over the whole run "
        f"and over its last {k} episodes.",
        "",
        f"| config | trials | whole run | last {k} episodes |",
        "|---|---:|---:|---:|",
    ]
    for config in spec.configs:
        m = metrics.get(config.name)
        if m is None:
            lines.append(f"| {config.name} | 0 | n/a | n/a |")
            continue
        run_mean, run_se = mean_and_stderr(m.run_mean)
        last_mean, last_se = mean_and_stderr(m.last_mean)
        lines.append(
            f"| {config.name} | {len(m.run_mean)} | {_f(run_mean)} +- {_f(run_se)} "
            f"| {_f(last_mean)} +- {_f(last_se)} |"
        )
    lines += [
        "",
        "## Pairwise Welch t-tests",
        "",
        "Welch's t-test (unequal variances, two-sided) on per-trial means; "
        "significant means p < 0.05.",
        "",
        f"| A | B | A - B (whole run) | p (whole run) | A - B (last {k}) | p (last {k}) |",
        "|---|---|---:|---:|---:|---:|",
    ]
    whole = pairwise_tests({n: m.run_mean for n, m in metrics.items()})
    for test in whole:
        last = welch_test(metrics[test.a].last_mean, metrics[test.b].last_mean)
        star = " *" if test.p < 0.05 else ""
        star_last = " *" if last.p < 0.05 else ""
        lines.append(
            f"| {test.a} | {test.b} | {_f(test.difference)} | {_p(test.p)}{star} "
            f"| {_f(last.difference)} | {_p(last.p)}{star_last} |"
        )
    lines += [
        "",
        "## The paper's claims",
        "",
        "| claim | test | measured | verdict |",
        "|---|---|---|---|",
    ]
    for result in claims:
        c = result.claim
        test = {
            "greater": f"A > B, Welch p < {c.alpha} ({c.metric})",
            "no_difference": f"Welch p >= {c.alpha} ({c.metric})",
            "learns": (
                f"last-k > the k from episode {c.from_episode + 1}, paired p < {c.alpha}"
                if c.from_episode
                else f"last-k > first-k, paired p < {c.alpha}"
            ),
            "positive": f"mean > 0, one-sample t-test p < {c.alpha} ({c.metric})",
        }[c.kind]
        lines.append(f"| {c.text} | {test} | {result.measured} | **{result.verdict}** |")
    lines += ["", "## Completeness", ""]
    missing_total = sum(len(v) for v in run.missing.values())
    if not missing_total and not run.failures and not run.corrupt:
        lines.append("Every trial is present and verified; no trial failed.")
    warning = run.mismatch_warning()
    if warning:
        lines.append(f"- **warning**: {warning}")
    for name, trials in run.missing.items():
        shown = ", ".join(map(str, trials[:20])) + (" ..." if len(trials) > 20 else "")
        lines.append(
            f"- {name}: {len(trials)} trial(s) missing ({shown}); "
            "run `geql run` again to compute them"
        )
    for path in run.corrupt:
        lines.append(f"- corrupt file moved aside: `{path}`")
    for failure in run.failures:
        last_line = str(failure.get("error", "")).strip().splitlines()[-1:] or [""]
        lines.append(
            f"- FAILED {failure['config']} trial {failure['trial']} after "
            f"{failure.get('attempts', '?')} attempt(s): `{last_line[0]}`"
        )
    return "\n".join(lines) + "\n"


INDEX_TITLE = "# geql reproduction"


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


def write_index(out_dir: str | Path, summaries: list[ReportSummary]) -> Path:
    """``README.md`` in ``out_dir`` linking every report with its claims' verdicts."""
    out_dir = Path(out_dir)
    lines = [
        INDEX_TITLE,
        "",
        "| figure | scale | trials | claims holding | failures | report |",
        "|---|---|---:|---:|---:|---|",
    ]
    for s in summaries:
        held = sum(c.holds is True for c in s.claims)
        rel = (
            s.report_path.relative_to(out_dir)
            if s.report_path.is_relative_to(out_dir)
            else s.report_path
        )
        lines.append(
            f"| {s.title} | {s.scale} | {s.trials_loaded}/{s.trials_expected} "
            f"| {held}/{len(s.claims)} | {s.failures} | [{rel}]({rel}) |"
        )
    lines += [""]
    for s in summaries:
        lines += [f"## {s.title} ({s.scale})", ""]
        lines += [f"- {c.verdict}: {c.claim.text}" for c in s.claims] or ["- no claims"]
        lines.append("")
    path = check_index_path(out_dir)
    atomic_write_bytes(path, "\n".join(lines).encode())
    return path
