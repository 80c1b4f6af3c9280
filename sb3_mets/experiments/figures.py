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


#: what the shaded band of a training curve is, written on every such figure
BAND = "line: mean over seeds; band: ± 1 std over seeds"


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
    runs: dict[str, list[str]], metrics: dict[str, str], env_steps: int, path: str, labels: dict[str, str], bins: int = 25
) -> str:
    """One panel per metric: each algorithm's mean over its seeds' runs, shaded ± one std over seeds (the legend
    says so on the figure)."""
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
                label=f"{labels.get(algo, algo)} ({len(run_dirs)} seed{'' if len(run_dirs) == 1 else 's'})",
            )
            ax.fill_between(centres[ok], (mean - std)[ok], (mean + std)[ok], alpha=0.2)
        ax.set_title(title)
        ax.set_xlabel("env steps (agent-steps / 3 UAVs)")
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=8, title=BAND, title_fontsize=8)
        else:  # no run logged this metric
            ax.text(0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes)
    for ax in list(axes.flat)[len(metrics) :]:
        ax.set_visible(False)
    return _save(fig, path)


def plot_snapshots(policy: Any, env_kwargs: dict, seed: int, path: str, steps=(1, 10, 30, 50), title: str = "") -> str:
    """Fig. 10: one episode (seed ``seed``, deterministic) drawn after the given steps, two pictures a row, each at
    its own resolution (no downscaling: the renderer's text stays legible)."""
    from sb3_mets.common.runs import record_flight

    frames = record_flight(policy, env_kwargs, seed, steps=[s for s in steps if s > 0])
    height, width = next(iter(frames.values())).shape[:2] if frames else (400, 400)
    ncols = min(len(frames), 2) or 1
    nrows = max((len(frames) + ncols - 1) // ncols, 1)
    fig, axes = _figure(nrows, ncols, size=(width / 100, height / 100 + 0.35))
    for ax, (t, frame) in zip(axes.flat, frames.items()):
        ax.imshow(frame, interpolation="none")
        ax.set_title(f"time step {t}", fontsize=14)
        ax.axis("off")
    for ax in list(axes.flat)[len(frames) :]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title, fontsize=15)
    return _save(fig, path)


def plot_decision_times(rows: list[dict[str, Any]], path: str, actor: str = "ETS-MAPPO actor (MAPPOPolicy, [64, 64])") -> str:
    """Fig. 11: decision time per UAV against the number of UAVs (20 × 20) and against the map side (3 UAVs).

    :param rows: ``{"n_uavs", "grid", "ms_per_uav"}`` (the SB3 model's ``predict``) and, where measured,
        ``"onnx_ms_per_uav"`` (the exported actor in ONNX Runtime): one series each
    :param actor: the actor timed, named in the figure's title
    """
    series = {"ms_per_uav": "SB3 predict (torch)", "onnx_ms_per_uav": "ONNX Runtime (exported actor)"}
    fig, axes = _figure(1, 2)
    panels = (
        (axes[0, 0], "n_uavs", lambda r: r["grid"] == 20, "UAVs (20 × 20 map)"),
        (axes[0, 1], "grid", lambda r: r["n_uavs"] == 3, "map side (3 UAVs)"),
    )
    for ax, x_key, keep, xlabel in panels:
        for key, label in series.items():
            points = sorted((r[x_key], r[key]) for r in rows if keep(r) and r.get(key) is not None)
            if points:
                xs, ys = zip(*points)
                ax.plot(xs, ys, marker="o", label=label)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("decision time per UAV (ms, median of calls)")
        ax.grid(alpha=0.3)
        ax.set_ylim(bottom=0)
        if ax.get_lines():
            ax.legend(fontsize=8)
    fig.suptitle(f"Decision time per UAV: {actor}, one UAV's observation in, its move out (CPU)")
    return _save(fig, path)
