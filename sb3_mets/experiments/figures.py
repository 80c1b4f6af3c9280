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


def _figure(nrows: int = 1, ncols: int = 1, size=(6.4, 4.2)):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(size[0] * ncols, size[1] * nrows), dpi=100, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes


def _save(fig, path: str) -> str:
    from sb3_mets.common.io import atomic_open

    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", bbox_inches="tight")
    return path


def training_curve(run_dir: str, metric: str, edges: np.ndarray) -> np.ndarray:
    """Mean ``metric`` of the training episodes (``monitor.csv``) in each bin of env steps (NaN where none
    ended). An episode's env step is the cumulative length of the episodes that ended up to it (all copies)."""
    path = os.path.join(run_dir, "monitor.csv")
    with open(path) as f:
        f.readline()  # the JSON header line
        rows = list(csv.DictReader(f))
    if not rows:
        return np.full(len(edges) - 1, np.nan)
    steps = np.cumsum([float(r["l"]) for r in rows])
    values = np.array([float(r[metric]) for r in rows])
    which = np.clip(np.digitize(steps, edges) - 1, 0, len(edges) - 2)
    sums = np.bincount(which, weights=values, minlength=len(edges) - 1)
    counts = np.bincount(which, minlength=len(edges) - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def plot_curves(
    runs: dict[str, list[str]], metrics: dict[str, str], env_steps: int, path: str, labels: dict[str, str], bins: int = 25
) -> str:
    """One panel per metric: each algorithm's mean over its seeds' runs, shaded ± one std over seeds."""
    edges = np.linspace(0, env_steps, bins + 1)
    centres = 0.5 * (edges[1:] + edges[:-1])
    ncols = 2 if len(metrics) > 1 else 1
    nrows = (len(metrics) + ncols - 1) // ncols
    fig, axes = _figure(nrows, ncols)
    for ax, (metric, title) in zip(axes.flat, metrics.items()):
        for algo, run_dirs in runs.items():
            curves = np.array([training_curve(d, metric, edges) for d in run_dirs])
            if not len(curves) or np.all(np.isnan(curves)):
                continue
            with warnings.catch_warnings():  # bins no episode ended in are NaN: "mean of empty slice"
                warnings.simplefilter("ignore", category=RuntimeWarning)
                mean, std = np.nanmean(curves, axis=0), np.nanstd(curves, axis=0)
            ok = np.isfinite(mean)  # bins no episode ended in are skipped, not drawn as gaps
            ax.plot(
                centres[ok],
                mean[ok],
                marker="." if ok.sum() < 10 else None,
                label=f"{labels.get(algo, algo)} ({len(run_dirs)} seeds)",
            )
            ax.fill_between(centres[ok], (mean - std)[ok], (mean + std)[ok], alpha=0.2)
        ax.set_title(title)
        ax.set_xlabel("env steps")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(metrics) :]:
        ax.set_visible(False)
    return _save(fig, path)


def plot_snapshots(policy: Any, env_kwargs: dict, seed: int, path: str, steps=(1, 10, 30, 50), title: str = "") -> str:
    """Fig. 10: one episode (seed ``seed``, deterministic) drawn after the given steps."""
    from sb3_mets.common.runs import record_flight

    frames = record_flight(policy, env_kwargs, seed, steps=[s for s in steps if s > 0])
    fig, axes = _figure(1, len(frames), size=(4.2, 4.0))
    for ax, (t, frame) in zip(axes.flat, frames.items()):
        ax.imshow(frame)
        ax.set_title(f"time step {t}")
        ax.axis("off")
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def plot_decision_times(rows: list[dict[str, Any]], path: str) -> str:
    """Fig. 11: decision time per UAV against the number of UAVs (20 × 20) and against the map side (3 UAVs)."""
    fig, axes = _figure(1, 2)
    by_uavs = sorted((r["n_uavs"], r["ms_per_uav"]) for r in rows if r["grid"] == 20)
    by_grid = sorted((r["grid"], r["ms_per_uav"]) for r in rows if r["n_uavs"] == 3)
    for ax, points, xlabel in ((axes[0, 0], by_uavs, "UAVs (20 × 20 map)"), (axes[0, 1], by_grid, "map side (3 UAVs)")):
        if points:
            xs, ys = zip(*points)
            ax.plot(xs, ys, marker="o")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("decision time per UAV (ms)")
        ax.grid(alpha=0.3)
        ax.set_ylim(bottom=0)
    return _save(fig, path)
