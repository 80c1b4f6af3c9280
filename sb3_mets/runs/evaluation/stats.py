"""The statistics of flown episodes, written once: mean, std and 95% interval per METS metric (docs/environment.md,
"Reward and metrics"), printable lines, and an evaluation's CSV and JSON files."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sb3_mets.common.records.io import write_csv, write_json
from sb3_mets.envs.core import METRIC_KEYS

__all__ = ["mean_ci", "summary_rows", "summarize", "report_lines", "write_evaluation", "SUMMARY_FIELDS"]


def _t95(n: int) -> float:
    """Student-t 97.5% quantile for n - 1 degrees of freedom (a table: no SciPy needed for this one number)."""
    table = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228}
    df = n - 1
    if df < 1:
        return math.nan
    if df in table:
        return table[df]
    return 1.96 + 2.4 / df  # within 0.3% of the exact quantile for df > 10


def mean_ci(values) -> tuple[float, float, float]:
    """(mean, std, 95% half-width of the mean) of ``values`` (std with n - 1; NaN half-width for one value)."""
    v = np.asarray(values, dtype=float)
    n = len(v)
    std = float(v.std(ddof=1)) if n > 1 else 0.0
    return float(v.mean()), std, (_t95(n) * std / math.sqrt(n)) if n > 1 else math.nan


def summary_rows(results: list[dict[str, float]]) -> list[dict[str, Any]]:
    """One row per METS metric: ``metric``, ``mean``, ``std`` (n - 1), ``ci95`` (half-width of the mean), ``episodes``."""
    rows = []
    for k in METRIC_KEYS:
        mean, std, ci = mean_ci([r[k] for r in results])
        rows.append({"metric": k, "mean": mean, "std": std, "ci95": ci, "episodes": len(results)})
    return rows


def summarize(results: list[dict[str, float]]) -> dict[str, tuple[float, float]]:
    """Mean and standard deviation (n - 1) of each metric."""
    return {r["metric"]: (r["mean"], r["std"]) for r in summary_rows(results)}


def report_lines(results: list[dict[str, float]], episodes: bool = True, ci: bool = False) -> list[str]:
    """Printable lines: (with ``episodes``) one per episode with its metrics and a ``mean ± std:`` heading, then each
    metric's mean ± std (with ``ci``: and the 95% half-width of the mean)."""

    def fmt(v) -> str:
        return f"{v:.3f}" if isinstance(v, float) else str(v)

    lines = []
    if episodes:
        lines += [
            f"  episode {i + 1:3d}  " + "  ".join(f"{k} {fmt(r[k])}" for k in METRIC_KEYS) for i, r in enumerate(results)
        ]
        lines.append("mean ± std:")
    for row in summary_rows(results):
        line = f"  {row['metric']:19s} {row['mean']:9.3f} ± "
        lines.append(line + (f"{row['std']:7.3f}   (± {row['ci95']:.3f})" if ci else f"{row['std']:.3f}"))
    return lines


#: the columns of an evaluation's summary CSV
SUMMARY_FIELDS = ["metric", "mean", "std", "ci95", "episodes"]


def write_evaluation(prefix: str, results: list[dict], meta: dict[str, Any]) -> list[str]:
    """Write ``prefix``.csv, ``prefix``_episodes.csv and ``prefix``.json (atomically); returns their paths."""
    summary = summary_rows(results)
    paths = [f"{prefix}.csv", f"{prefix}_episodes.csv", f"{prefix}.json"]
    write_csv(paths[0], summary, SUMMARY_FIELDS)
    episodes = [
        {"episode": i, "seed": meta["seed"] + i, **{k: float(r[k]) for k in METRIC_KEYS}} for i, r in enumerate(results)
    ]
    write_csv(paths[1], episodes, ["episode", "seed", *METRIC_KEYS])
    data = {**meta, "summary": {r["metric"]: {k: r[k] for k in ("mean", "std", "ci95")} for r in summary}}
    data["per_episode"] = episodes
    write_json(paths[2], _json_safe(data))
    return paths


def _json_safe(x):
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, (np.floating, np.integer)):
        return _json_safe(x.item())
    return x
