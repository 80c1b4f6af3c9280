"""The paper's figures as PNG (matplotlib): training curves (Figs. 8, 9, 12), episode snapshots (Fig. 10),
decision time per UAV (Fig. 11)."""

from __future__ import annotations

import csv
import os
import warnings
from typing import Any

import numpy as np

__all__ = ["training_curve", "plot_curves", "plot_snapshots", "plot_decision_times"]

#: Fig. 9's panels: metric -> axis title
FIG9_METRICS = {
    "coverage_rate": "(a) area coverage rate",
    "first_searches": "(b) target initial searches",
    "searches_again": "(c) target re-searches",
    "collisions": "(d) collisions",
}


#: Figs. 8, 9 and 12's y axes: metric -> label, with its unit (the training episodes' metrics, ``monitor.csv``)
YLABELS = {
    "episode_reward": "episode reward (sum of R)",
    "coverage_rate": "coverage (scanned / all cells)",
    "first_searches": "initial searches (per episode)",
    "searches_again": "re-searches (per episode)",
    "collisions": "collisions (UAV-steps / episode)",
}
#: the training curves' x axis
STEPS_LABEL = "env steps (agent-steps / 3 UAVs)"
#: what the shaded band of a training curve is, written on every such figure
BAND = "line: mean over seeds; band: ± 1 std over seeds"

#: the width (px) a figure is shown at: the README's picture and the docs pages on GitHub (about 900 px)
SHOWN_PX = 900
#: the smallest text (px) a figure may show at ``SHOWN_PX``: every size below is chosen so that
#: ``TEXT * DPI / 72 * min(1, SHOWN_PX / saved width) >= MIN_TEXT_PX`` for every figure (``test_figures``)
MIN_TEXT_PX = 10
DPI = 120  # the PNGs' resolution (pixels per inch)
TEXT = 11  # points: ticks, axis labels, legends, panel statistics (the smallest text of every figure)
TITLE = 13  # points: panel titles; the figure's title 1 pt more


def _figure(nrows: int = 1, ncols: int = 1, size=(6.0, 4.0), extra=(0.0, 0.0)):
    """A figure of ``nrows`` × ``ncols`` panels of ``size`` inches each, plus ``extra`` inches (colour key,
    legend), laid out by matplotlib's constrained layout."""
    from matplotlib.figure import Figure

    figsize = (size[0] * ncols + extra[0], size[1] * nrows + extra[1])
    fig = Figure(figsize=figsize, dpi=DPI, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False)
    for ax in axes.flat:
        _style(ax)
    return fig, axes


def _style(ax) -> None:
    """Every tick label (also those drawn later) and the axes' offset texts at :data:`TEXT` points."""
    ax.tick_params(labelsize=TEXT)
    ax.xaxis.get_offset_text().set_fontsize(TEXT)
    ax.yaxis.get_offset_text().set_fontsize(TEXT)


def _legend(fig, axes, max_cols: int, order=(), **kwargs):
    """One legend for the whole figure, below the panels (outside every axes: nothing drawn over the data), with
    each label of the panels once, in the order they first appear (those in ``order`` first, in its order), read
    row by row; None when no panel has one."""
    handles, labels = [], []
    for ax in axes:
        for h, label in zip(*ax.get_legend_handles_labels()):
            if label not in labels:
                handles.append(h)
                labels.append(label)
    if not handles:
        return None
    rank = {label: i for i, label in enumerate(order)}
    pairs = sorted(zip(handles, labels), key=lambda p: rank.get(p[1], len(rank)))  # stable: the rest as they came
    n = len(pairs)
    rows = -(-n // max_cols)
    ncols = -(-n // rows)  # balanced rows: 8 entries in 3 columns are 3 + 3 + 2, 4 in 3 are 2 + 2
    # matplotlib fills a legend column by column: give it the entries so that they read row by row
    pairs = [pairs[r * ncols + c] for c in range(ncols) for r in range(rows) if r * ncols + c < n]
    kwargs = {"fontsize": TEXT, "title_fontsize": TEXT, "frameon": False, **kwargs}
    return fig.legend(*zip(*pairs), loc="outside lower center", ncols=ncols, **kwargs)


def _save(fig, path: str) -> str:
    from sb3_mets.common.records.io import atomic_open

    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", dpi=fig.dpi, bbox_inches="tight", pad_inches=0.08)
    return path


def training_curve(run_dir: str, metric: str, edges: np.ndarray) -> np.ndarray:
    """Mean ``metric`` of the training episodes (``monitor.csv``) in each bin of env steps (NaN where none
    ended). An episode's env step is the cumulative team length (``length``; ``l`` counts agent-steps) of the
    episodes that ended up to it (all copies)."""
    path = os.path.join(run_dir, "monitor.csv")
    with open(path) as f:
        f.readline()  # the JSON header line
        rows = list(csv.DictReader(f))
    if not rows:
        return np.full(len(edges) - 1, np.nan)
    steps = np.cumsum([float(r["length"]) for r in rows])
    values = np.array([float(r[metric]) for r in rows])
    which = np.clip(np.digitize(steps, edges) - 1, 0, len(edges) - 2)
    sums = np.bincount(which, weights=values, minlength=len(edges) - 1)
    counts = np.bincount(which, minlength=len(edges) - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def plot_curves(
    runs: dict[str, list[str]],
    metrics: dict[str, str],
    env_steps: int,
    path: str,
    labels: dict[str, str],
    bins: int = 25,
    ylabels: dict[str, str] | None = None,
) -> str:
    """One panel per metric (titled ``metrics[metric]``; its y axis :data:`YLABELS` or ``ylabels``): each
    algorithm's mean over its seeds' runs, shaded ± one std over seeds; one legend below the panels, whose title
    says what the band is."""
    from matplotlib.ticker import EngFormatter

    ylabels = {**YLABELS, **(ylabels or {})}
    edges = np.linspace(0, env_steps, bins + 1)
    centres = 0.5 * (edges[1:] + edges[:-1])
    ncols = 2 if len(metrics) > 1 else 1
    nrows = (len(metrics) + ncols - 1) // ncols
    fig, axes = _figure(nrows, ncols, size=(6.0, 4.0) if ncols > 1 else (7.5, 4.5), extra=(0.0, 1.0))
    used = list(axes.flat)[: len(metrics)]
    for ax, (metric, title) in zip(used, metrics.items()):
        for algo, run_dirs in runs.items():
            curves = np.array([training_curve(d, metric, edges) for d in run_dirs])
            if not len(curves) or np.all(np.isnan(curves)):
                continue
            with warnings.catch_warnings():  # bins no episode ended in are NaN: "mean of empty slice"
                warnings.simplefilter("ignore", category=RuntimeWarning)
                mean, std = np.nanmean(curves, axis=0), np.nanstd(curves, axis=0)
            ok = np.isfinite(mean)  # bins no episode ended in are skipped, not drawn as gaps
            (line,) = ax.plot(
                centres[ok],
                mean[ok],
                marker="." if ok.sum() < 10 else None,
                label=f"{labels.get(algo, algo)} ({len(run_dirs)} seed{'' if len(run_dirs) == 1 else 's'})",
            )
            ax.fill_between(centres[ok], (mean - std)[ok], (mean + std)[ok], alpha=0.2, color=line.get_color())
        ax.set_title(title, fontsize=TITLE)
        ax.set_xlabel(STEPS_LABEL, fontsize=TEXT)
        ax.set_ylabel(ylabels.get(metric, f"{metric} (per episode)"), fontsize=TEXT)
        ax.xaxis.set_major_formatter(EngFormatter(sep=""))  # 500k, 1M, 1.5M: no "1e6" in a corner
        ax.set_xlim(0, env_steps)
        ax.grid(alpha=0.3)
        if not ax.lines:  # no run logged this metric
            ax.text(0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes, fontsize=TEXT)
    _legend(fig, used, 4 if ncols > 1 else 3, title=BAND)
    for ax in list(axes.flat)[len(metrics) :]:
        ax.set_visible(False)
    return _save(fig, path)


def plot_snapshots(policy: Any, env_kwargs: dict, seed: int, path: str, steps=(1, 10, 30, 50), title: str = "") -> str:
    """Fig. 10: one episode (seed ``seed``, deterministic) drawn after the given steps, two maps a row, each with
    the episode's statistics so far under its title; one belief key and one legend for all of them."""
    from sb3_mets.envs import mets_v1
    from sb3_mets.envs.rendering import BELIEF_LABEL, MARKS, draw_map, episode_lines
    from sb3_mets.runs.evaluation.flights import pettingzoo_flight

    env = mets_v1.parallel_env(render_mode="rgb_array", **env_kwargs)  # a render mode: the env keeps the trails
    wanted = sorted({s for s in steps if 0 < s <= env.config.max_steps})
    nx, ny = env.config.grid_size
    ncols = min(len(wanted), 2) or 1
    nrows = max((len(wanted) + ncols - 1) // ncols, 1)
    side = 4.8  # inches: a map's longer side
    size = (side * nx / max(nx, ny) + 0.8, side * ny / max(nx, ny) + 1.4)  # + its y label; its title and x label
    fig, axes = _figure(nrows, ncols, size=size, extra=(1.2, 1.3))  # + the key; the legend and the title
    panels = list(axes.flat)
    drawn, shading = [], None
    try:
        for t, _ in enumerate(pettingzoo_flight(policy, env, seed)):  # t = 0: the reset
            if t in wanted:
                ax = panels[len(drawn)]
                shading = draw_map(ax, env.core, 0, env._history, text=TEXT)
                lines = episode_lines(env.core.metrics(0))
                ax.set_title("\n".join([f"time step {t}", *lines]), fontsize=TEXT, linespacing=1.4)
                drawn.append(ax)
            if t >= max(wanted, default=0):
                break
    finally:
        env.close()
    for ax in panels[len(drawn) :]:
        ax.set_visible(False)
    if shading is not None:
        key = fig.colorbar(shading, ax=drawn, location="right", shrink=0.6, aspect=30, ticks=[0, 0.25, 0.5, 0.75, 1])
        key.set_label(BELIEF_LABEL, fontsize=TEXT)
        key.ax.tick_params(labelsize=TEXT)
    _legend(fig, drawn, 5, order=MARKS)
    if title:
        fig.suptitle(title, fontsize=TITLE + 1)
    return _save(fig, path)


def plot_decision_times(rows: list[dict[str, Any]], path: str, actor: str = "ETS-MAPPO actor (MAPPOPolicy, [64, 64])") -> str:
    """Fig. 11: decision time per UAV against the number of UAVs (20 × 20) and against the map side (3 UAVs).

    :param rows: ``{"n_uavs", "grid", "ms_per_uav"}`` (the SB3 model's ``predict``) and, where measured,
        ``"onnx_ms_per_uav"`` (the exported actor in ONNX Runtime): one series each
    :param actor: the actor timed, named in the figure's title
    """
    series = {"ms_per_uav": "SB3 predict (torch)", "onnx_ms_per_uav": "ONNX Runtime (exported actor)"}
    fig, axes = _figure(1, 2, size=(6.0, 4.0), extra=(0.0, 1.2))
    panels = (
        (axes[0, 0], "n_uavs", lambda r: r["grid"] == 20, "number of UAVs (20 × 20 map)"),
        (axes[0, 1], "grid", lambda r: r["n_uavs"] == 3, "map side (cells; 3 UAVs)"),
    )
    for ax, x_key, keep, xlabel in panels:
        for i, (key, label) in enumerate(series.items()):
            points = sorted((r[x_key], r[key]) for r in rows if keep(r) and r.get(key) is not None)
            if points:
                xs, ys = zip(*points)
                ax.plot(xs, ys, marker="o", label=label, color=f"C{i}")  # one colour per series in both panels
        ax.set_xlabel(xlabel, fontsize=TEXT)
        ax.set_ylabel("decision time per UAV (ms,\nmedian of calls)", fontsize=TEXT)
        ax.grid(alpha=0.3)
        ax.set_ylim(bottom=0)
    _legend(fig, [a for a, *_ in panels], 2)
    fig.suptitle(f"Decision time per UAV: {actor},\none UAV's observation in, its move out (CPU)", fontsize=TITLE + 1)
    return _save(fig, path)
