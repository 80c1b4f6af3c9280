"""The paper's tables (2–6) from evaluation results, as Markdown and CSV."""

from __future__ import annotations

import math
import os
from typing import Any

from sb3_mets.common.records.io import write_csv, write_text
from sb3_mets.runs.evaluation.stats import mean_ci

__all__ = ["Table", "TABLE2_METRICS", "TABLE4_METRICS", "label", "labels"]

#: Table 2's (and 3's, 6's) columns: metric key -> the paper's heading; escapes (the ceiling of re-searches)
#: is ours
TABLE2_METRICS = {
    "episode_reward": "Average Reward",
    "coverage_rate": "Area Coverage Rate",
    "collisions": "Number of Collisions",
    "first_searches": "Number of Target Initial Searches",
    "searches_again": "Number of Target Re-Searches",
    "escapes": "Number of Target Escapes",
}
#: Table 4's: the repeat ratio in place of collisions
TABLE4_METRICS = {
    "episode_reward": "Average Reward",
    "coverage_rate": "Area Coverage Rate",
    "repeat_ratio": "Percentage of Initial Repeat Target Searches",
    "first_searches": "Number of Target Initial Searches",
    "searches_again": "Number of Target Re-Searches",
    "escapes": "Number of Target Escapes",
}


def labels() -> dict[str, str]:
    """The learners' and the planners' names in tables and figures: the registry's (``sb3_mets.algos.LABELS``, each
    declared by its learner or planner)."""
    from sb3_mets.algos import LABELS  # the registry imports the learners, and so torch: loaded on first use

    return LABELS


def label(name: str) -> str:
    """``name``'s label in tables and figures (:func:`labels`), or the name itself where none is declared."""
    return labels().get(name, name)


def _fmt(mean: float, spread: float | tuple[float, float] | None) -> str:
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return "—"
    digits = 2
    if isinstance(spread, tuple):  # a confidence interval (low, high)
        return f"{mean:.{digits}f} [{spread[0]:.{digits}f}, {spread[1]:.{digits}f}]"
    if spread is None or math.isnan(spread):
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {spread:.{digits}f}"


class Table:
    """Rows of labelled cells (mean, spread) under the paper's headings; written as ``name.md`` and ``name.csv``.

    ``paper``: the paper's figures for this table (:mod:`sb3_mets.experiments.paper_values`), by the row's first
    ``paper_keys`` key values as strings; each cell of such a row shows the paper's value beside it, in brackets
    (and in a ``METRIC_paper`` CSV column).

    ``intervals``: the cells are (point, (low, high)), a confidence interval, shown as ``point [low, high]`` and
    written as ``METRIC_low`` and ``METRIC_high`` CSV columns in place of ``METRIC_spread``."""

    def __init__(
        self,
        name: str,
        title: str,
        keys: list[str],
        metrics: dict[str, str],
        note: str = "",
        paper: dict[tuple[str, ...], dict[str, float]] | None = None,
        paper_keys: int = 1,
        intervals: bool = False,
    ) -> None:
        self.name, self.title, self.keys, self.metrics, self.note = name, title, keys, metrics, note
        self.paper, self.paper_keys, self.intervals = paper or {}, paper_keys, intervals
        self.rows: list[tuple[list[Any], dict[str, tuple[float, Any]]]] = []

    def add(self, key_values: list[Any], cells: dict[str, tuple[float, Any]]) -> None:
        self.rows.append((key_values, cells))

    def paper_row(self, key_values: list[Any]) -> dict[str, float]:
        """The paper's figures for a row (empty where the paper has no such row)."""
        return self.paper.get(tuple(str(v) for v in key_values[: self.paper_keys]), {})

    def markdown(self) -> str:
        heads = [*self.keys, *self.metrics.values()]
        title = self.title + (" (the paper's value in brackets)" if self.paper else "")
        lines = [f"**{title}**", "", "| " + " | ".join(heads) + " |", "|" + " --- |" * len(heads)]
        for key_values, cells in self.rows:
            paper = self.paper_row(key_values)
            values = [
                _fmt(*cells.get(m, (math.nan, None))) + (f" ({paper[m]:.2f})" if m in paper else "") for m in self.metrics
            ]
            lines.append("| " + " | ".join([*map(str, key_values), *values]) + " |")
        if self.note:
            lines += ["", self.note]
        return "\n".join(lines) + "\n"

    def write(self, folder: str) -> list[str]:
        fields = [k.lower().replace(" ", "_") for k in self.keys]
        for m in self.metrics:
            fields += [m, *([f"{m}_low", f"{m}_high"] if self.intervals else [f"{m}_spread"])]
            fields += [f"{m}_paper"] if self.paper else []
        rows = []
        for key_values, cells in self.rows:
            row = dict(zip(fields, key_values))
            paper = self.paper_row(key_values)
            for m in self.metrics:
                mean, spread = cells.get(m, (math.nan, None))
                row[m] = mean
                if self.intervals:
                    row[f"{m}_low"], row[f"{m}_high"] = spread if isinstance(spread, tuple) else (None, None)
                else:
                    row[f"{m}_spread"] = spread
                if self.paper:
                    row[f"{m}_paper"] = paper.get(m)
            rows.append(row)
        md, csv_path = os.path.join(folder, f"{self.name}.md"), os.path.join(folder, f"{self.name}.csv")
        write_text(md, self.markdown())
        write_csv(csv_path, rows, fields)
        return [md, csv_path]


def episode_cells(evaluation: dict[str, Any] | None) -> dict[str, tuple[float, float | None]]:
    """Mean ± std over the episodes of one evaluation (the paper's protocol: one model, 20 episodes)."""
    if evaluation is None:
        return {}
    return {k: (v["mean"], v["std"]) for k, v in evaluation["summary"].items()}


def seed_cells(evaluations: list[dict[str, Any]]) -> dict[str, tuple[float, float | None]]:
    """Mean over seeds of each seed's episode mean ± the 95% confidence half-width over seeds (Student t)."""
    if not evaluations:
        return {}
    out = {}
    for key in evaluations[0]["summary"]:
        mean, _, ci = mean_ci([e["summary"][key]["mean"] for e in evaluations])
        out[key] = (mean, ci)
    return out
