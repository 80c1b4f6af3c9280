"""The protocol's test results and the paper's Tables 2–6 made from them.

:class:`Evaluations` names every evaluation the tables need (each finished training's model and each planner,
on the default scenario and on the generalization ones) and reads them back from their cached files;
:func:`paper_tables` lays them out as the paper does. Each table comes twice: the first seed's models (mean ±
std over the episodes, as the paper reports one model, with the planners as extra rows) and ``*_seeds`` over
the seeds (mean of the per-seed means ± 95% confidence half-width, Student t).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sb3_mets.experiments.jobs import EvalJob, TrainJob
from sb3_mets.experiments.paper_values import PAPER_TABLE2, PAPER_TABLE3, PAPER_TABLE4, PAPER_TABLE6
from sb3_mets.experiments.tables import TABLE2_METRICS, TABLE4_METRICS, Table, episode_cells, label, seed_cells

__all__ = ["Evaluations", "paper_tables", "MAX_STEPS", "N_TARGETS"]

#: Table 3's episode lengths and Table 4's target numbers at test time
MAX_STEPS = (50, 60, 80, 100)
N_TARGETS = (5, 10, 15)
#: the generalization tests: the env value changed, its values
SCENARIOS = (("max_steps", MAX_STEPS), ("n_targets", N_TARGETS))


@dataclass(frozen=True)
class Evaluations:
    """The tests of the finished trainings ``done`` (by algorithm) and of the planners, ``episodes`` episodes
    from ``eval_seed`` each, cached under ``out/eval``."""

    done: dict[str, list[TrainJob]]
    seeds: list[int]
    episodes: int
    eval_seed: int
    out: str

    def first(self, algo: str) -> TrainJob | None:
        """The first seed's finished training of ``algo`` (the paper's one test model), if any."""
        return next((j for j in self.done.get(algo, []) if j.seed == self.seeds[0]), None)

    def job(self, algo: str, train: TrainJob | None = None, scenario: dict | None = None) -> EvalJob:
        """The evaluation of ``train``'s model (a planner without one) on the default scenario or ``scenario``."""
        model, seed = (None, None) if train is None else (train.model_path, train.seed)
        return EvalJob(algo, model, seed, tuple(sorted((scenario or {}).items())), self.episodes, self.eval_seed, self.out)

    def wanted(self, learned: list[str], planners: list[str], extra: list[str] = ()) -> list[EvalJob]:
        """Every evaluation the tables need: each finished model (of ``learned`` and of the extra rows ``extra``)
        and each planner on every scenario."""
        jobs = [self.job(a, j) for a in [*learned, *extra] for j in self.done[a]] + [self.job(p) for p in planners]
        for key, values in SCENARIOS:
            jobs += [self.job(a, j, {key: v}) for a in [*learned, *extra] for j in self.done[a] for v in values]
            jobs += [self.job(p, None, {key: v}) for p in planners for v in values]
        return jobs

    def of(self, algo: str, train: TrainJob | None = None, scenario: dict | None = None) -> dict[str, Any] | None:
        """An evaluation's result (its cached file); None where it failed (its table cells stay empty)."""
        try:
            return self.job(algo, train, scenario).run()
        except Exception:  # noqa: BLE001 - the evaluation phase reported the failure
            return None

    def per_seed(self, algo: str, scenario: dict | None = None) -> list[dict[str, Any]]:
        """Every finished seed's evaluation of ``algo`` (on ``scenario``), for a table over seeds."""
        return [e for e in (self.of(algo, j, scenario) for j in self.done[algo]) if e is not None]


def paper_tables(
    ev: Evaluations, order: list[str], ablation: list[str], planners: list[str], extra: list[str] = ()
) -> list[Table]:
    """Tables 2–6 of the learners ``order`` (those with a first-seed model, in the paper's order), the
    ablation rows ``ablation`` and the planners; the learners ``extra`` are extra rows of Tables 2–4."""
    return [
        *_table2(ev, [*order, *extra], planners),
        *_generalization(ev, [*order, *extra], planners),
        *_ablation(ev, ablation),
    ]


def _table2(ev: Evaluations, order: list[str], planners: list[str]) -> list[Table]:
    """Table 2: the first seed's models with the planners as extra rows, over the seeds, and seed by seed."""
    seed1 = f"seed-{ev.seeds[0]} models, {ev.episodes} episodes, mean ± std"
    t2 = Table("table2", f"Table 2. Test results ({seed1})", ["Algorithms"], TABLE2_METRICS, paper=PAPER_TABLE2)
    over = Table(
        "table2_seeds",
        f"Table 2 over seeds {ev.seeds}: mean of the per-seed means ± 95% CI half-width",
        ["Algorithms", "Seeds"],
        TABLE2_METRICS,
        paper=PAPER_TABLE2,
    )
    by_seed = Table(
        "table2_per_seed",
        f"Table 2 seed by seed (each seed's model, {ev.episodes} episodes, mean ± std)",
        ["Algorithms", "Seed"],
        TABLE2_METRICS,
    )
    for a in order:
        t2.add([label(a)], episode_cells(ev.of(a, ev.first(a))))
        evaluations = ev.per_seed(a)
        over.add([label(a), len(evaluations)], seed_cells(evaluations))
        for e in evaluations:
            by_seed.add([label(a), e["train_seed"]], episode_cells(e))
    for p in planners:
        t2.add([label(p)], episode_cells(ev.of(p)))
    return [t2, over, by_seed]


def _generalization(ev: Evaluations, order: list[str], planners: list[str]) -> list[Table]:
    """Tables 3 (``max_steps``) and 4 (``n_targets``) at test time: the first seed's models (planners as extra
    rows) and every seed's."""
    tables = []
    for name, (key, values), metrics, head, paper in (
        ("table3", SCENARIOS[0], TABLE2_METRICS, "Time Steps", PAPER_TABLE3),
        ("table4", SCENARIOS[1], TABLE4_METRICS, "Target Numbers", PAPER_TABLE4),
    ):
        title = f"Table {name[-1]}. Changing {key} at test time"
        t = Table(
            name,
            f"{title} (seed-{ev.seeds[0]} models, {ev.episodes} episodes, mean ± std)",
            ["Algorithms", head],
            metrics,
            paper=paper,
            paper_keys=2,
        )
        over = Table(
            f"{name}_seeds",
            f"{title}, over seeds {ev.seeds}: mean of the per-seed means ± 95% CI half-width",
            ["Algorithms", head, "Seeds"],
            metrics,
            paper=paper,
            paper_keys=2,
        )
        for a in order:
            for v in values:
                t.add([label(a), v], episode_cells(ev.of(a, ev.first(a), {key: v})))
        for p in planners:
            for v in values:
                t.add([label(p), v], episode_cells(ev.of(p, None, {key: v})))
        for a in order:
            for v in values:
                evaluations = ev.per_seed(a, {key: v})
                over.add([label(a), v, len(evaluations)], seed_cells(evaluations))
        tables += [t, over]
    return tables


def _ablation(ev: Evaluations, ablation: list[str]) -> list[Table]:
    """Table 5 (which parts each ablation row has) and Table 6 (their results), seed 1 and over the seeds."""
    from sb3_mets.algos import ALGOS
    from sb3_mets.common.nets.extractors import STEEExtractor

    t5 = Table("table5", "Table 5. Ablation setup (√ used, × not used)", ["Algorithms", "STEE Network", "GCLA Mechanism"], {})
    for a in ablation:
        cls = ALGOS[a]
        t5.add([label(a), "√" if cls.default_critic is STEEExtractor else "×", "√" if cls.env_reads["gcla"] else "×"], {})
    t6 = Table(
        "table6",
        f"Table 6. Ablation results (seed-{ev.seeds[0]} models, {ev.episodes} episodes, mean ± std)",
        ["Algorithms"],
        TABLE2_METRICS,
        paper=PAPER_TABLE6,
    )
    over = Table(
        "table6_seeds",
        f"Table 6 over seeds {ev.seeds}: mean of the per-seed means ± 95% CI half-width",
        ["Algorithms", "Seeds"],
        TABLE2_METRICS,
        paper=PAPER_TABLE6,
    )
    for a in ablation:
        t6.add([label(a)], episode_cells(ev.of(a, ev.first(a))))
        evaluations = ev.per_seed(a)
        over.add([label(a), len(evaluations)], seed_cells(evaluations))
    return [t5, t6, over]
