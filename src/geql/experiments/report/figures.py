"""The report's figures, drawn from its computed data into PNGs beside ``report.md``."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from geql.experiments.plots import (
    CurveStyle,
    plot_panels,
    plot_performance_profile,
    plot_running_average,
    plot_step_profile,
    style_for,
)
from geql.experiments.report.compute import Curve, ReportData
from geql.experiments.report.steps import games_of
from geql.experiments.specs import ExperimentSpec

FIGURE = "running-average.png"
PROFILE_FIGURE = "performance-profile.png"
WALLCLOCK_FIGURE = "running-average-wallclock.png"
DEFAULT_YLABEL = "Running average per-episode return"


@dataclass(frozen=True)
class Figures:
    """The figures written, each ``None`` when its data is absent."""

    running_average: Path | None  # no config has a trial
    wallclock: Path | None  # the spec does not ask for compute, or no trials
    step_profile: Path | None  # the spec has no profile, or no trial holds its values
    performance_profile: Path | None  # no config has 2 trials


def _styles(spec: ExperimentSpec) -> dict[str, CurveStyle]:
    return {c.name: style_for(c) for c in spec.configs}


def _step_profile_figure(spec: ExperimentSpec, data: ReportData, run_dir: Path) -> Path | None:
    """The spec's per-step profile, each config in the profile's own colour if it gives one."""
    profile = spec.profile
    if profile is None or not data.profiles:
        return None
    styles = _styles(spec)
    for name, color in profile.colors.items():
        styles[name] = replace(styles[name], color=color)
    ylabel = profile.ylabel or f"{profile.key} relative to the start"
    title = f"{spec.title}: {profile.key} over an episode"
    path = run_dir / f"{profile.key}-profile.png"
    return plot_step_profile(data.profiles, styles, path, title, ylabel)


def _by_steps_or_games(
    spec: ExperimentSpec, data: ReportData, run_dir: Path
) -> tuple[Path, Path | None]:
    """The running return against env steps (or episodes), one panel per game, and the clock.

    The wall-clock figure is drawn for specs that ask for compute and for every step budget.
    """
    styles = _styles(spec)
    if data.grid is not None:
        steps = {name: data.grid for name in data.curves}
        xlabel = "Env steps"
    else:
        steps = {name: np.arange(1, len(c[0]) + 1) for name, c in data.curves.items()}
        xlabel = "Episode"
    ylabel = spec.ylabel
    if data.grid is not None and spec.ylabel == DEFAULT_YLABEL:
        ylabel = f"Mean return of the last {spec.last_k} episodes"
    groups = games_of(spec)

    def panels(names_of: dict[str, list[str]]) -> dict[str, dict[str, Curve]]:
        titled = {}
        for game, names in names_of.items():
            curves = {n: data.curves[n] for n in names if n in data.curves}
            if curves:
                titled[spec.game(game).label or game if game else spec.title] = curves
        return titled

    running = plot_panels(
        panels(groups), styles, run_dir / FIGURE, spec.title, ylabel, steps, xlabel
    )
    wallclock = None
    if spec.compute or data.grid is not None:
        wallclock = plot_panels(
            panels(groups), styles, run_dir / WALLCLOCK_FIGURE, spec.title, ylabel,
            data.clocks, "Training wall-clock seconds (mean over trials)",
        )  # fmt: skip
    return running, wallclock


def draw_figures(spec: ExperimentSpec, data: ReportData, run_dir: Path) -> Figures:
    """Write every figure ``data`` has the numbers for into ``run_dir``."""
    running = wallclock = performance = None
    if data.present and (spec.games or data.grid is not None):
        running, wallclock = _by_steps_or_games(spec, data, run_dir)
    elif data.present:
        path = run_dir / FIGURE
        running = plot_running_average(data.curves, _styles(spec), path, spec.title, spec.ylabel)
        if spec.compute:
            wallclock = plot_running_average(
                data.curves, _styles(spec), run_dir / WALLCLOCK_FIGURE, spec.title, spec.ylabel,
                x=data.clocks, xlabel="Training wall-clock seconds (mean over trials)",
            )  # fmt: skip
    if data.robust is not None:
        performance = plot_performance_profile(
            data.robust.taus,
            data.robust.profiles,
            _styles(spec),
            run_dir / PROFILE_FIGURE,
            spec.title,
            "tau (a trial's mean return over the run)",
        )
    return Figures(running, wallclock, _step_profile_figure(spec, data, run_dir), performance)
