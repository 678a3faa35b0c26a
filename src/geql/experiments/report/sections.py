"""``report.md``'s sections, each rendered by a small function from the computed data."""

from __future__ import annotations

import math

from geql.experiments.claims import ClaimResult
from geql.experiments.report.compute import ComputeRow, MeanAndError, ReportData
from geql.experiments.report.figures import Figures
from geql.experiments.report.load import LoadedRun
from geql.experiments.report.markdown import document, image, section, table
from geql.experiments.report.summary import claim_test


def _f(value: float | None, digits: int = 3) -> str:
    return "n/a" if value is None or math.isnan(value) else f"{value:.{digits}f}"


def _p(value: float) -> str:
    if math.isnan(value):
        return "n/a"
    return f"{value:.2e}" if value < 1e-3 else f"{value:.3f}"


def _pm(value: MeanAndError | None) -> str:
    """``mean +- stderr`` to 3 decimals, or n/a where there is none."""
    if value is None:
        return "n/a"
    return f"{_f(value.mean)} +- {_f(value.stderr)}"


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


def header(run: LoadedRun, written: str) -> list[str]:
    """The title, the spec's description and what the run was: scale, hash, software, time."""
    spec, manifest = run.spec, run.manifest
    envs = (
        f"env `{spec.env_id}`"
        if not spec.games
        else f"{len(spec.games)} games: " + ", ".join(f"`{g.env_id}`" for g in spec.games)
    )
    facts = [
        f"- scale: `{manifest.scale}`, {manifest.trials} trials x "
        f"{manifest.budget} per config; {envs} "
        f"{spec.env_kwargs or ''}",
        f"- spec hash `{manifest.spec_hash[:16]}`, geql {manifest.geql_version}, "
        f"root seed {manifest.root_seed} ({manifest.seeding})",
        _software_line(run.environments),
        f"- written {written}",
    ]
    return section(f"{spec.title} — reproduction report", spec.description.strip(), facts, level=1)


def figure(run: LoadedRun, figures: Figures) -> list[str]:
    """The running average of every config."""
    shown = (
        []
        if figures.running_average is None
        else [image(run.spec.title, figures.running_average.name)]
    )
    if run.manifest.steps is not None:
        text = (
            f"Running return against env steps: for each trial, the value at env step s is the "
            f"mean return of the last {run.spec.last_k} episodes it had finished by step s "
            "(fewer at the start); the curve is the mean over trials and the band is +-2 "
            "standard errors across trials (ddof=1)."
        )
    else:
        text = (
            "Running average per-episode return: for each trial, the value at episode t is the "
            "mean of its returns over episodes 1..t; the curve is the mean over trials and the "
            "band is +-2 standard errors across trials (ddof=1)."
        )
    panels = " One panel per game." if run.spec.games else ""
    return section("Figure", *shown, text + panels)


def _last_k(run: LoadedRun) -> int:
    # On a step budget, a trial with fewer than k episodes is averaged over all of them.
    if run.manifest.episodes is None:
        return run.spec.last_k
    return min(run.spec.last_k, run.manifest.episodes)


def final_performance(run: LoadedRun, data: ReportData) -> list[str]:
    """Each config's mean return over the whole run and over its last k episodes."""
    k = _last_k(run)
    fewer = " (all of them, in a trial with fewer)" if run.manifest.steps is not None else ""
    text = (
        f"Mean over trials (+- standard error) of each trial's mean return over the whole run "
        f"and over its last {k} episodes{fewer}."
    )
    if not run.spec.games:
        rows = [
            [row.config, str(row.trials), _pm(row.whole_run), _pm(row.last_k)] for row in data.final
        ]
        return section(
            "Final performance",
            text,
            table(["config", "trials", "whole run", f"last {k} episodes"], "lrrr", rows),
        )
    blocks: list[str] = [text]
    reference = run.spec.reference_label or "the reference"
    for game in run.spec.games:
        rows = []
        for row in data.final:
            config = run.spec.config(row.config)
            if config.game != game.name:
                continue
            ratio = ""
            if game.reference is not None and row.last_k is not None:
                ratio = _f(row.last_k.mean / game.reference, 2)
            cells = [config.base_name(), str(row.trials), _pm(row.whole_run), _pm(row.last_k)]
            rows.append(cells + [ratio])
        ref = "" if game.reference is None else f" ({reference}: {game.reference:g})"
        blocks += [
            f"**{game.label or game.name}** (`{game.env_id}`){ref}",
            table(
                ["config", "trials", "whole run", f"last {k} episodes", f"last {k} / reference"],
                "lrrrr",
                rows,
            ),
        ]
    return section("Final performance", *blocks)


def game_aggregates(run: LoadedRun, data: ReportData) -> list[str] | None:
    """The IQM, mean and median over games of the normalised final returns (rliable)."""
    if not data.aggregates:
        return None
    spec = run.spec
    k = _last_k(run)
    rows = []
    for name, values in data.aggregates.items():
        cells = [name, str(len(data.normalised[name]))]
        for what in ("IQM", "mean", "median"):
            v = values[what]
            cells.append(f"{_f(v.value, 2)} [{_f(v.low, 2)}, {_f(v.high, 2)}]")
        rows.append(cells)
    games = ", ".join(f"{g.name} {g.reference:g}" for g in spec.games)
    return section(
        "Aggregate over games",
        f"Each trial's mean return over its last {k} episodes divided by the game's reference "
        f"return ({spec.reference_label or 'the reference'}: {games}), so 1.0 is the "
        "reference's level on every game; then, with rliable (Agarwal et al. 2021), the "
        "interquartile mean (IQM), mean and median over all games' runs of those scores, with "
        "95% stratified bootstrap confidence intervals (runs resampled within each game). Each "
        "game contributes as many runs as the game with the fewest.",
        table(["config", "runs per game", "IQM [95% CI]", "mean", "median"], "lrlll", rows),
    )


def _significance(p: float) -> str:
    return f"{_p(p)}{' *' if p < 0.05 else ''}"


def welch_tests(run: LoadedRun, data: ReportData) -> list[str]:
    """Every pair of configs, compared over the whole run and over the last k episodes."""
    k = _last_k(run)
    rows = [
        [
            row.whole_run.a,
            row.whole_run.b,
            _f(row.whole_run.difference),
            _significance(row.whole_run.p),
            _f(row.last_k.difference),
            _significance(row.last_k.p),
        ]
        for row in data.welch
    ]
    columns = ["A", "B", "A - B (whole run)", "p (whole run)", f"A - B (last {k})", f"p (last {k})"]
    within = " Configs are compared within each game." if run.spec.games else ""
    return section(
        "Pairwise Welch t-tests",
        "Welch's t-test (unequal variances, two-sided) on per-trial means; "
        "significant means p < 0.05." + within,
        table(columns, "llrrrr", rows),
    )


def claims(results: list[ClaimResult]) -> list[str]:
    """Each of the paper's claims, its test, what was measured and the verdict."""
    rows = [[r.claim.text, claim_test(r.claim), r.measured, f"**{r.verdict}**"] for r in results]
    return section(
        "The paper's claims", table(["claim", "test", "measured", "verdict"], "llll", rows)
    )


def completeness(run: LoadedRun) -> list[str]:
    """Every trial missing, corrupt or failed, and trial files that do not fit the manifest."""
    items = []
    missing_total = sum(len(v) for v in run.missing.values())
    if not missing_total and not run.failures and not run.corrupt:
        items.append("Every trial is present and verified; no trial failed.")
    warning = run.mismatch_warning()
    if warning:
        items.append(f"- **warning**: {warning}")
    for name, trials in run.missing.items():
        shown = ", ".join(map(str, trials[:20])) + (" ..." if len(trials) > 20 else "")
        items.append(
            f"- {name}: {len(trials)} trial(s) missing ({shown}); "
            "run `geql run` again to compute them"
        )
    items += [f"- corrupt file moved aside: `{path}`" for path in run.corrupt]
    for failure in run.failures:
        last_line = failure.error.strip().splitlines()[-1:] or [""]
        items.append(
            f"- FAILED {failure.config} trial {failure.trial} after "
            f"{failure.attempts} attempt(s): `{last_line[0]}`"
        )
    return section("Completeness", items)


def greedy(run: LoadedRun, data: ReportData) -> list[str] | None:
    """The greedy policies after the run, beside the paper's numbers (if the spec has them)."""
    if not run.spec.greedy_episodes:
        return None
    rows = [
        [
            row.config,
            str(row.trials),
            f"{row.greedy.mean:.2f} +- {row.greedy.stderr:.2f}",
            f"{row.paper:g}" if row.paper is not None else "",
        ]
        for row in data.greedy
    ]
    return section(
        "The greedy policy after the run",
        f"Each trial's greedy policy (argmax Q, no exploration) played "
        f"{run.spec.greedy_episodes} fresh episode(s) after its last training episode; mean +- "
        "one standard error over trials.",
        table(["config", "trials", "greedy return", "the paper"], "lrrr", rows),
    )


def _compute_cells(row: ComputeRow, model_size: bool) -> list[str]:
    cpu = row.cpu_seconds
    cells = [
        row.config,
        str(row.trials),
        f"{row.seconds.mean:.3g} +- {row.seconds.stderr:.2g}",
        "n/a" if cpu is None else f"{cpu.mean:.3g} +- {cpu.stderr:.2g}",
        f"{row.steps_per_second:,.0f}",
    ]
    if model_size:
        size = row.model_megabytes
        cells.append("n/a" if size is None else f"{size:.2f} MB")
    return cells


def compute(run: LoadedRun, data: ReportData, figures: Figures) -> list[str] | None:
    """Wall and CPU time per trial and env steps per second for every config.

    With the spec's ``compute``, also the saved model's size and the returns against wall-clock
    time.
    """
    if not data.present:
        return None
    spec = run.spec
    columns = ["config", "trials", "seconds per trial", "CPU seconds per trial", "env steps/s"]
    columns += ["model on disk"] if spec.compute else []
    rows = [_compute_cells(row, spec.compute) for row in data.compute]
    blocks = [
        "Training wall time per trial (each trial on one core, one thread), the CPU time its "
        "process spent (which leaves out time spent waiting for a core while other jobs ran; "
        "n/a for results written before it was recorded), env steps per second of wall time "
        "over all its episodes"
        + (", and the size of its saved model" if spec.compute else "")
        + "; mean +- one standard error over trials.",
        table(columns, "l" + "r" * (len(columns) - 1), rows),
    ]
    if figures.wallclock is not None:
        blocks += [
            "The running average against the mean training wall-clock time instead of episodes:"
            if run.manifest.steps is None
            else "The running return against the mean training wall-clock time instead of env "
            "steps:",
            image(f"{spec.title} against wall-clock time", figures.wallclock.name),
        ]
    return section("Compute", *blocks)


def step_profile(run: LoadedRun, figures: Figures) -> list[str] | None:
    """The spec's per-step profile figure, when it was drawn."""
    profile = run.spec.profile
    if profile is None or figures.step_profile is None:
        return None
    return section(
        f"{profile.key.capitalize()} profile",
        f"{profile.key} relative to the start of the episode at every step, averaged over "
        f"trials and over each of {profile.blocks} parts of the run.",
        image(f"{profile.key} profile", figures.step_profile.name),
    )


def robust(run: LoadedRun, data: ReportData, figures: Figures) -> list[str] | None:
    """IQMs, probabilities of improvement and the performance profile (rliable)."""
    stats = data.robust
    if stats is None or figures.performance_profile is None:
        return None
    k = run.spec.last_k
    rows = []
    for config in run.spec.configs:
        whole, last = stats.iqm_run.get(config.name), stats.iqm_last.get(config.name)
        if whole is not None and last is not None:
            rows.append(
                [
                    config.name,
                    _f(whole.value),
                    f"[{_f(whole.low)}, {_f(whole.high)}]",
                    _f(last.value),
                    f"[{_f(last.low)}, {_f(last.high)}]",
                ]
            )
    blocks = [
        "Computed with rliable (Agarwal et al. 2021; see docs/experiments.md): the interquartile "
        "mean (IQM) of the per-trial scores with its 95% stratified bootstrap confidence "
        f"interval, over the whole run and over the last {k} episodes.",
        table(["config", "IQM (whole run)", "95% CI", f"IQM (last {k})", "95% CI"], "lrlrl", rows),
    ]
    if stats.improvement:
        pairs = [
            [a, b, _f(v.value, 2), f"[{_f(v.low, 2)}, {_f(v.high, 2)}]"]
            for (a, b), v in stats.improvement.items()
        ]
        blocks += [
            "Probability of improvement P(A > B): the chance that a random trial of A scores "
            "higher than a random trial of B over the whole run (ties count half), for the "
            "pairs the claims compare, with 95% bootstrap intervals.",
            table(["A", "B", "P(A > B)", "95% CI"], "llrl", pairs),
        ]
    blocks += [
        "Performance profile: the fraction of trials whose mean return over the run exceeds "
        "each threshold tau, with 95% bootstrap bands; a curve above another is better at every "
        "threshold.",
        image("performance profile", figures.performance_profile.name),
    ]
    return section("Robust aggregate statistics", *blocks)


def render(run: LoadedRun, data: ReportData, figures: Figures, written: str) -> str:
    """The whole of ``report.md``: the sections in order, those without data left out."""
    sections = [
        header(run, written),
        figure(run, figures),
        final_performance(run, data),
        welch_tests(run, data),
        claims(data.claims),
        completeness(run),
        greedy(run, data),
        compute(run, data, figures),
        step_profile(run, figures),
        robust(run, data, figures),
        game_aggregates(run, data),
    ]
    return document([s for s in sections if s is not None])
