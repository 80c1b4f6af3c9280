"""Reliable statistics of the test results, after Agarwal et al., "Deep Reinforcement Learning at the Edge of the
Statistical Precipice" (NeurIPS 2021), with their library rliable.

Each row of Table 2 is a score matrix of runs × tasks: a run is one seed's model (a planner is one run), a task one
of the test layouts (the episode seeds from the evaluation seed on, the same for every row), a score one episode's
metric (the episode reward by default). From these matrices: the interquartile mean (IQM) and the mean with 95%
stratified-bootstrap confidence intervals, the probability of improvement of each row over a baseline (the
greedy planner, MAPPO) with its interval, and performance profiles (the fraction of runs × layouts whose score is
above τ).

The point estimates are rliable's own (:mod:`rliable.metrics`). The intervals are rliable's stratified bootstrap
(``rliable.library.get_interval_estimates``, percentile method): in each replicate, every layout's runs are drawn
with replacement from that layout's runs, each matrix of a statistic of several on its own. The draws here are
those rliable makes from numpy's global generator after ``np.random.seed(seed)``, taken from a
``numpy.random.RandomState(seed)`` of their own (the tests check the intervals equal rliable's where
``rliable.library`` imports), and the statistics of the replicates are vectorized. ``rliable.library`` itself is
not called: its bootstrap draws from numpy's global generator whatever ``random_state`` it is given; in rliable
1.2.0 it needs ``arch`` < 8 (arch 8 dropped the ``random_state`` it passes), which does not import with pandas >= 3;
and ``metrics.probability_of_improvement`` runs a Mann-Whitney test per layout (about 0.1 s a call on a busy
2-core machine: minutes per interval).

A planner is one run. Resampling a matrix of one run gives it back unchanged, so a planner's own intervals are its
point values (zero width): there is no spread across runs to resample, which is no claim that another planner seed
would score the same. In a probability of improvement over a planner, the interval comes from the other row's
runs alone.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from sb3_mets.experiments.tables import Table, label

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from sb3_mets.experiments.paper_tables import Evaluations

__all__ = [
    "REPS",
    "SEED",
    "BASELINES",
    "score_matrix",
    "score_matrices",
    "aggregate_iqm",
    "aggregate_mean",
    "probability_of_improvement",
    "score_distribution",
    "get_interval_estimates",
    "create_performance_profile",
    "plot_performance_profiles",
    "reliable_table",
    "paper_reliable",
]

#: bootstrap replicates per interval: rliable's get_interval_estimates defaults to 50,000, which is slow; 2,000
#: (the default of its create_performance_profile) make the whole table in seconds
REPS = 2000
#: the seed every bootstrap starts from (each row's on its own: a row's intervals do not depend on the other rows)
SEED = 0
#: the rows each row's probability of improvement is taken over
BASELINES = ("greedy_entropy", "mappo")
INSTALL = "pip install 'sb3_mets[experiments]'"


def _rliable(module: str = "metrics"):
    """``rliable.metrics`` (or another of its modules); an ImportError naming the extra where rliable is missing."""
    try:
        return importlib.import_module(f"rliable.{module}")
    except ImportError as err:
        raise ImportError(f"the reliable statistics need rliable ({err}): {INSTALL}", name=err.name) from err


# ---------------------------------------------------------------------------------------------- score matrices


def _episodes(evaluation: dict[str, Any], metric: str) -> tuple[tuple[int, ...], np.ndarray]:
    """An evaluation's episodes by layout: their episode seeds (sorted) and their ``metric``."""
    episodes = sorted(evaluation["per_episode"], key=lambda e: e["seed"])
    return tuple(int(e["seed"]) for e in episodes), np.array([float(e[metric]) for e in episodes])


def score_matrix(evaluations: Sequence[dict[str, Any]], metric: str = "episode_reward") -> np.ndarray:
    """The runs × tasks matrix of ``metric``: a row per evaluation (a run: one seed's model, or a planner), a
    column per test layout (a task: an episode seed, in increasing order). Raises ValueError when there is no
    evaluation or when they were not run on the same layouts."""
    if not evaluations:
        raise ValueError("no evaluation to make a score matrix of")
    seeds, scores = zip(*(_episodes(e, metric) for e in evaluations))
    if len(set(seeds)) > 1:
        raise ValueError(f"the evaluations are not on the same test layouts (episode seeds): {sorted(set(seeds))}")
    return np.stack(scores)


def score_matrices(
    ev: Evaluations, learners: Sequence[str], planners: Sequence[str], metric: str = "episode_reward"
) -> dict[str, np.ndarray]:
    """Score matrices by algorithm: every learner over its finished seeds (3 × 20 in the protocol), every planner
    as one run (1 × 20); those without an evaluation are left out. All are on the same layouts (checked)."""
    runs = {a: ev.per_seed(a) for a in learners if a in ev.done}
    runs |= {p: [e] for p in planners if (e := ev.of(p)) is not None}
    runs = {a: r for a, r in runs.items() if r}
    if not runs:
        return {}
    scores = score_matrix([e for r in runs.values() for e in r], metric)  # one matrix: every row on the same layouts
    ends = np.cumsum([len(r) for r in runs.values()])
    return {a: scores[end - len(r) : end] for (a, r), end in zip(runs.items(), ends)}


# -------------------------------------------------------------------------------------------------- statistics
# Each takes score matrices (runs, tasks), computed by rliable, or bootstrap replicates of them (reps, runs, tasks),
# one value per replicate (vectorized; the tests check they equal rliable's on every replicate).


def aggregate_iqm(scores: np.ndarray) -> float | np.ndarray:
    """The interquartile mean: the mean of the middle 50% of all the runs × tasks scores (a 25% trimmed mean)."""
    scores = np.asarray(scores, dtype=float)
    if scores.ndim == 2:
        return float(_rliable().aggregate_iqm(scores))
    from scipy.stats import trim_mean

    return trim_mean(scores.reshape(*scores.shape[:-2], -1), 0.25, axis=-1)


def aggregate_mean(scores: np.ndarray) -> float | np.ndarray:
    """The mean over tasks of the mean score over runs."""
    scores = np.asarray(scores, dtype=float)
    if scores.ndim == 2:
        return float(_rliable().aggregate_mean(scores))
    return scores.mean(axis=-2).mean(axis=-1)


def probability_of_improvement(scores_x: np.ndarray, scores_y: np.ndarray) -> float | np.ndarray:
    """The probability that a run of X scores above a run of Y on a task (ties count half), averaged over the tasks:
    0.5 when X is as likely to do worse as better, 1 when every score of X is above every score of Y on its task.
    The matrices may have different numbers of runs, not of tasks."""
    scores_x, scores_y = np.asarray(scores_x, dtype=float), np.asarray(scores_y, dtype=float)
    if scores_x.ndim == 2 and scores_y.ndim == 2:
        return float(_rliable().probability_of_improvement(scores_x, scores_y))
    x, y = scores_x[..., :, None, :], scores_y[..., None, :, :]  # (..., runs_x, runs_y, tasks)
    wins = (x > y).mean(axis=(-3, -2)) + 0.5 * (x == y).mean(axis=(-3, -2))  # Mann-Whitney U / (runs_x runs_y)
    return wins.mean(axis=-1)


def score_distribution(scores: np.ndarray, tau_list: Sequence[float] | np.ndarray) -> np.ndarray:
    """The performance profile: the fraction of all runs × tasks scores above each τ of ``tau_list`` (rliable's
    score distribution)."""
    scores = np.asarray(scores, dtype=float)
    return (scores[..., None] > np.asarray(tau_list, dtype=float)).mean(axis=(-3, -2))


# ------------------------------------------------------------------------------------------ interval estimates


def _resample(scores: Sequence[np.ndarray], reps: int, rng: np.random.RandomState) -> list[np.ndarray]:
    """``reps`` stratified-bootstrap replicates (reps, runs, tasks) of each matrix: each task's runs drawn with
    replacement from that task's, each matrix on its own, in rliable's order (each replicate's draws for every
    matrix in turn)."""
    # rliable draws ``np.random.choice(runs, (runs, tasks))``, that is ``randint(0, runs, (runs, tasks))``, per matrix
    # and replicate; one matrix's replicates are the same values drawn at once
    if len(scores) == 1:
        draws = [rng.randint(0, len(scores[0]), (reps, *scores[0].shape))]
    else:
        draws = [np.stack(d) for d in zip(*([rng.randint(0, len(m), m.shape) for m in scores] for _ in range(reps)))]
    return [m[runs, np.arange(m.shape[1])] for m, runs in zip(scores, draws)]


def get_interval_estimates(
    score_dict: Mapping[Any, np.ndarray | Sequence[np.ndarray]],
    func: Callable[..., Any],
    reps: int = REPS,
    confidence_interval_size: float = 0.95,
    seed: int = SEED,
) -> tuple[dict[Any, np.ndarray], dict[Any, np.ndarray]]:
    """Point estimates and stratified-bootstrap percentile confidence intervals of ``func`` for every entry of
    ``score_dict`` (a score matrix, or a list of them for a statistic of several such as a probability of
    improvement), as rliable's ``library.get_interval_estimates``: ({key: point}, {key: array (2, ...), the
    lower and upper bounds}).

    ``func`` gets the matrices themselves for the point estimate, and their replicates (reps, runs, tasks) for the
    interval (the statistics of this module take both; a function of several statistics stacks them on the last
    axis). Every entry's bootstrap starts from ``seed``."""
    low = 100 * (1 - confidence_interval_size) / 2
    points, intervals = {}, {}
    for key, scores in score_dict.items():
        matrices = [np.asarray(s, dtype=float) for s in ([scores] if isinstance(scores, np.ndarray) else scores)]
        points[key] = np.asarray(func(*matrices))
        replicates = np.asarray(func(*_resample(matrices, reps, np.random.RandomState(seed))))
        intervals[key] = np.percentile(replicates, [low, 100 - low], axis=0)
    return points, intervals


def create_performance_profile(
    score_dict: Mapping[Any, np.ndarray],
    tau_list: Sequence[float] | np.ndarray,
    reps: int = REPS,
    confidence_interval_size: float = 0.95,
    seed: int = SEED,
) -> tuple[dict[Any, np.ndarray], dict[Any, np.ndarray]]:
    """Every entry's performance profile (its score distribution at each τ) and its confidence band, as rliable's
    ``library.create_performance_profile``: ({key: profile}, {key: array (2, len(tau_list))})."""
    return get_interval_estimates(score_dict, lambda s: score_distribution(s, tau_list), reps, confidence_interval_size, seed)


def _iqm_and_mean(scores: np.ndarray) -> np.ndarray:
    return np.stack([aggregate_iqm(scores), aggregate_mean(scores)], axis=-1)


# ---------------------------------------------------------------------------------------------- table, figure


def reliable_table(
    score_dict: Mapping[str, np.ndarray],
    baselines: Sequence[str] = BASELINES,
    reps: int = REPS,
    seed: int = SEED,
    name: str = "table2_rliable",
    title: str = "Reliable statistics (Agarwal et al., 2021)",
    note: str = "",
) -> Table:
    """A row per algorithm of ``score_dict`` (its label, its runs): the IQM and the mean, and the probability of
    improvement over each baseline, each with its 95% confidence interval. A probability over a baseline without a
    row, or over the row itself, is left empty."""
    headings = {"iqm": "IQM [95% CI]", "mean": "Mean [95% CI]"}
    for b in baselines:
        headings[f"poi_{b}"] = f"P(improvement over {label(b).removesuffix(' (planner)')}) [95% CI]"
    points, cis = get_interval_estimates(score_dict, _iqm_and_mean, reps, seed=seed)
    pairs = {(a, b): [score_dict[a], score_dict[b]] for a in score_dict for b in baselines if b in score_dict and b != a}
    poi, poi_cis = get_interval_estimates(pairs, probability_of_improvement, reps, seed=seed)
    table = Table(name, title, ["Algorithms", "Runs"], headings, note=note, intervals=True)
    for a, scores in score_dict.items():
        cells = {m: (float(points[a][i]), (float(cis[a][0, i]), float(cis[a][1, i]))) for i, m in enumerate(("iqm", "mean"))}
        for b in baselines:
            if (a, b) in poi:
                cells[f"poi_{b}"] = (float(poi[a, b]), (float(poi_cis[a, b][0]), float(poi_cis[a, b][1])))
        table.add([label(a), len(scores)], cells)
    return table


def plot_performance_profiles(
    profiles: Mapping[str, np.ndarray],
    profile_cis: Mapping[str, np.ndarray],
    tau_list: Sequence[float] | np.ndarray,
    xlabel: str = "episode reward τ",
    dashed: Sequence[str] = (),
    title: str = "Performance profiles",
) -> Figure:
    """The profiles (by legend label) with their confidence bands, drawn by rliable's
    ``plot_utils.plot_performance_profiles`` on a figure of their own (900 × 450 px, the legend beside the axes;
    text of 10 pt and more); the labels of ``dashed`` (the planners) are dashed, in greys."""
    from matplotlib import colormaps
    from matplotlib.figure import Figure

    plot_utils = _rliable("plot_utils")
    fig = Figure(figsize=(9.0, 4.5), dpi=100, layout="constrained")  # 900 × 450 px, the legend included
    ax = fig.subplots()
    solid = [k for k in profiles if k not in dashed]
    greys = ["black", "dimgray", "darkgray"]
    colors = {k: colormaps["tab10"].colors[i % 10] for i, k in enumerate(solid)}
    colors |= {k: greys[i % len(greys)] for i, k in enumerate(k for k in profiles if k in dashed)}
    linestyles = {k: "solid" if i < 10 else "dashdot" for i, k in enumerate(solid)} | {k: "dashed" for k in dashed}
    plot_utils.plot_performance_profiles(
        dict(profiles),
        tau_list,
        performance_profile_cis=dict(profile_cis),
        ax=ax,
        colors=colors,
        linestyles=linestyles,
        xlabel=xlabel,
        ylabel="fraction of runs with score > τ",
        labelsize=12,
        ticklabelsize=10,
    )
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right upper", fontsize=10, frameon=False, title="band: 95% CI", title_fontsize=10)
    ax.set_title(title, fontsize=12)
    return fig


def paper_reliable(
    ev: Evaluations,
    learners: Sequence[str],
    planners: Sequence[str],
    out: str,
    metric: str = "episode_reward",
    reps: int = REPS,
    seed: int = SEED,
) -> tuple[list[Table], list[str]]:
    """The protocol's reliable statistics of Table 2's rows (``learners``, then ``planners``): the table
    ``table2_rliable`` (for the caller to write) and the performance profiles, written to
    ``out/figures/performance_profile.png``; nothing where no row has an evaluation."""
    from sb3_mets.common.records.io import atomic_open

    scores = score_matrices(ev, learners, planners, metric)
    if not scores:
        return [], []
    tasks = next(iter(scores.values())).shape[1]
    what = metric.replace("_", " ")
    layouts = f"{tasks} test layouts (episode seeds {ev.eval_seed}–{ev.eval_seed + tasks - 1})"
    title = (
        f"Table 2, reliable statistics (Agarwal et al., 2021): {what} of each seed's model (seeds {ev.seeds}; "
        f"a planner: one run) on the {layouts}, with 95% stratified-bootstrap confidence intervals"
    )
    note = (
        f"IQM: the mean of the middle 50% of a row's runs × layouts scores. Mean: over the layouts, of the mean over "
        f"the runs. P(improvement over Y): the probability that a run of the row scores above a run of Y on a layout "
        f"(ties count half), averaged over the layouts; 0.5: as likely worse as better. Intervals: percentile, "
        f"{reps} bootstrap replicates (each layout's runs drawn with replacement; seed {seed}). A planner is one run, "
        f"which resampling gives back unchanged: its own intervals are its values, and an interval over a planner "
        f"comes from the other row's runs alone."
    )
    table = reliable_table(scores, reps=reps, seed=seed, title=title, note=note)
    everything = np.concatenate([s.ravel() for s in scores.values()])
    taus = np.linspace(everything.min(), everything.max(), 101)
    profiles, cis = create_performance_profile(scores, taus, reps, seed=seed)
    names = {a: label(a) for a in scores}
    fig = plot_performance_profiles(
        {names[a]: p for a, p in profiles.items()},
        {names[a]: c for a, c in cis.items()},
        taus,
        xlabel=f"{what} τ",
        dashed=[names[p] for p in planners if p in scores],
        title=f"Performance profiles: {what} of every run on {tasks} layouts",
    )
    path = os.path.join(out, "figures", "performance_profile.png")
    with atomic_open(path, "wb") as f:  # at the figure's own size (the constrained layout fits the legend in)
        fig.savefig(f, format="png")
    return [table], [path]
