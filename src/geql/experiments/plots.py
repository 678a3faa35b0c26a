"""Figures in the paper's style: running-average curves with +-2 standard-error bands.

Default legend (the paper's): color by approximator (red booster, blue forest, green batchboost,
black linear), line style by exploration (solid IAUU, dashed uniform), bands on IAUU configs. A
spec's config may override ``color``, ``linestyle``, ``label`` and ``band`` (n-Chain: IAUU solid,
RMax dashed, Q-learning dotted, bands on all).
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from geql import registry
from geql.atomic import atomic_write_bytes
from geql.experiments.specs import ConfigSpec
from geql.registry import Component


def _method(name: str) -> Component | None:
    """The registered approximator or stand-alone agent ``name`` (its colour and label)."""
    if name in registry.names("approximator"):
        return registry.get("approximator", name)
    return registry.standalone_agent(name)


EXPLORATION_LINESTYLES = {"iauu": "-", "uniform": "--", None: "-"}
EXPLORATION_LABELS = {"iauu": "IAUU", "uniform": "uniform"}


@dataclass(frozen=True)
class CurveStyle:
    """How one config is drawn."""

    label: str
    color: str
    linestyle: str
    band: bool


def style_for(config: ConfigSpec) -> CurveStyle:
    """The config's own style fields, falling back to the paper's legend."""
    method = _method(config.approximator)
    default_label = method.label if method is not None else config.approximator
    if config.exploration:
        default_label += f", {EXPLORATION_LABELS.get(config.exploration, config.exploration)}"
    return CurveStyle(
        label=config.label or default_label,
        color=config.color or (method.color if method is not None else None) or "gray",
        linestyle=config.linestyle or EXPLORATION_LINESTYLES.get(config.exploration, "-"),
        band=config.exploration == "iauu" if config.band is None else config.band,
    )


def _save_png(fig, path: str | Path) -> Path:  # noqa: ANN001 - a matplotlib Figure
    """Write ``fig`` as a PNG through the atomic writer; return the path."""
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    atomic_write_bytes(Path(path), buffer.getvalue())
    return Path(path)


def plot_running_average(
    curves: dict[str, tuple[np.ndarray, np.ndarray]],
    styles: dict[str, CurveStyle],
    path: str | Path,
    title: str,
    ylabel: str = "Running average per-episode return",
    band_sigmas: float = 2.0,
    x: dict[str, np.ndarray] | None = None,
    xlabel: str = "Episode",
) -> Path:
    """Draw ``curves`` (config -> (mean, standard error) per episode) and save a PNG.

    The x axis is the episode, or ``x[config]`` (e.g. mean wall-clock seconds) when given.
    """
    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib import pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 4.2), dpi=120)
    try:
        for name, (mean, stderr) in curves.items():
            style = styles[name]
            episodes = np.arange(1, len(mean) + 1) if x is None else x[name]
            ax.plot(
                episodes,
                mean,
                color=style.color,
                linestyle=style.linestyle,
                linewidth=1.6,
                label=style.label,
            )
            if style.band:
                ax.fill_between(
                    episodes,
                    mean - band_sigmas * stderr,
                    mean + band_sigmas * stderr,
                    color=style.color,
                    alpha=0.15,
                    linewidth=0,
                )
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(f"{title} (bands: +-{band_sigmas:g} standard errors)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
        return _save_png(fig, path)
    finally:
        plt.close(fig)


def plot_step_profile(
    profiles: dict[str, list[tuple[int, int, np.ndarray]]],
    styles: dict[str, CurveStyle],
    path: str | Path,
    title: str,
    ylabel: str,
) -> Path:
    """One panel per block of episodes, one line per config: a per-step value over an episode."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib import pyplot as plt

    n_panels = max(len(blocks) for blocks in profiles.values())
    fig, axes = plt.subplots(
        1, n_panels, figsize=(3.2 * n_panels, 3.4), dpi=120, sharey=True, squeeze=False
    )
    try:
        for name, blocks in profiles.items():
            style = styles[name]
            for ax, (first, last, profile) in zip(axes[0], blocks, strict=False):
                ax.plot(
                    np.arange(len(profile)),
                    profile,
                    color=style.color,
                    linestyle=style.linestyle,
                    linewidth=1.5,
                    label=style.label,
                )
                ax.set_title(f"episodes {first}-{last}", fontsize=9)
                ax.set_xlabel("step")
                ax.grid(alpha=0.3)
        axes[0][0].set_ylabel(ylabel)
        axes[0][0].legend(fontsize=7, loc="best")
        fig.suptitle(title, fontsize=10)
        return _save_png(fig, path)
    finally:
        plt.close(fig)


def plot_performance_profile(
    taus: np.ndarray,
    profiles: dict[str, tuple[np.ndarray, np.ndarray]],
    styles: dict[str, CurveStyle],
    path: str | Path,
    title: str,
    xlabel: str,
) -> Path:
    """Share of trials scoring above each threshold, one line per config.

    95% bootstrap bands where the config's style has bands (the IAUU configs, as in the running
    averages).
    """
    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib import pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=120)
    try:
        for name, (fraction, ci) in profiles.items():
            style = styles[name]
            ax.plot(taus, fraction, color=style.color, linestyle=style.linestyle, label=style.label)
            if style.band:
                ax.fill_between(taus, ci[0], ci[1], color=style.color, alpha=0.15, linewidth=0)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("fraction of trials with score > tau")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
        ax.set_title(f"{title}: performance profile", fontsize=10)
        return _save_png(fig, path)
    finally:
        plt.close(fig)


def plot_panels(
    panels: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]],
    styles: dict[str, CurveStyle],
    path: str | Path,
    title: str,
    ylabel: str,
    x: dict[str, np.ndarray],
    xlabel: str,
    band_sigmas: float = 2.0,
) -> Path:
    """One panel per entry of ``panels`` (a game: config -> (mean, standard error)), in a row.

    Each config is drawn against ``x[config]``; the legend, shared by all panels, is the first
    panel's.
    """
    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib import pyplot as plt

    columns = min(len(panels), 3)
    rows = -(-len(panels) // columns)
    fig, axes = plt.subplots(
        rows, columns, figsize=(4.2 * columns, 3.3 * rows), dpi=110, squeeze=False
    )
    try:
        for ax, (panel, curves) in zip(axes.flat, panels.items(), strict=False):
            for name, (mean, stderr) in curves.items():
                style = styles[name]
                ax.plot(
                    x[name], mean, color=style.color, linestyle=style.linestyle,
                    linewidth=1.4, label=style.label,
                )  # fmt: skip
                if style.band:
                    ax.fill_between(
                        x[name], mean - band_sigmas * stderr, mean + band_sigmas * stderr,
                        color=style.color, alpha=0.15, linewidth=0,
                    )  # fmt: skip
            ax.set_title(panel, fontsize=9)
            ax.set_xlabel(xlabel, fontsize=8)
            ax.grid(alpha=0.3)
        for ax in axes.flat[len(panels) :]:
            ax.axis("off")
        for row in axes:
            row[0].set_ylabel(ylabel, fontsize=8)
        axes.flat[0].legend(fontsize=7, loc="best")
        fig.suptitle(f"{title} (bands: +-{band_sigmas:g} standard errors)", fontsize=10)
        return _save_png(fig, path)
    finally:
        plt.close(fig)
