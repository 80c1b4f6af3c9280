"""The reliable statistics (Agarwal et al., 2021): IQM, mean, probability of improvement with stratified-bootstrap
intervals, the score matrices from cached evaluations, the rliable table and the performance-profile figure."""

from __future__ import annotations

import csv
import hashlib
import json
import struct
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("rliable", reason="the experiments extra (pip install -e '.[experiments]') is not installed")

from sb3_mets.experiments import reliable  # noqa: E402
from sb3_mets.experiments.jobs import EvalJob, TrainJob  # noqa: E402
from sb3_mets.experiments.paper_tables import Evaluations  # noqa: E402

REPS = 300  # enough for the checks, fast


def test_iqm_is_the_mean_of_the_middle_half():
    scores = np.array([[1.0, 8.0, 3.0, 100.0], [5.0, 2.0, 7.0, 4.0]])  # sorted 1 2 3 4 5 7 8 100: the middle half 3 4 5 7
    assert reliable.aggregate_iqm(scores) == pytest.approx((3 + 4 + 5 + 7) / 4)
    assert reliable.aggregate_mean(scores) == pytest.approx(130 / 8)
    replicates = np.stack([scores, scores + 1])  # a leading axis of replicates: one value each
    np.testing.assert_allclose(reliable.aggregate_iqm(replicates), [4.75, 5.75])
    np.testing.assert_allclose(reliable.aggregate_mean(replicates), [130 / 8, 138 / 8])


def test_probability_of_improvement():
    rng = np.random.default_rng(0)
    y = rng.uniform(0, 1, (2, 5))
    x = rng.uniform(2, 3, (3, 5))  # every score of X above every score of Y, layout by layout
    assert reliable.probability_of_improvement(x, y) == 1.0
    assert reliable.probability_of_improvement(y, x) == 0.0
    assert reliable.probability_of_improvement(x, x) == 0.5  # identical matrices
    assert reliable.probability_of_improvement(x[:1], y[:1]) == 1.0  # one run each
    # on one layout X beats both runs of Y once in 3 runs, ties twice: (2 + 2 * 0.5) / 6; on the others, always
    x2, y2 = x.copy(), y.copy()
    x2[:, 0], y2[:, 0] = [5.0, 1.0, 0.0], [1.0, 1.0]
    assert reliable.probability_of_improvement(x2, y2) == pytest.approx((3 / 6 + 4) / 5)


def test_the_vectorized_statistics_equal_rliables_on_every_replicate():
    from rliable import metrics

    rng = np.random.default_rng(1)
    xs, ys = rng.integers(0, 4, (6, 3, 7)).astype(float), rng.integers(0, 4, (6, 2, 7)).astype(float)  # many ties
    for name, ours in (("aggregate_iqm", reliable.aggregate_iqm), ("aggregate_mean", reliable.aggregate_mean)):
        np.testing.assert_allclose(ours(xs), [getattr(metrics, name)(x) for x in xs])
    np.testing.assert_allclose(
        reliable.probability_of_improvement(xs, ys), [metrics.probability_of_improvement(x, y) for x, y in zip(xs, ys)]
    )
    taus = np.linspace(-1, 4, 11)
    np.testing.assert_allclose(reliable.score_distribution(xs, taus), [[np.mean(x > t) for t in taus] for x in xs])


def test_intervals_are_seeded_and_one_run_has_none_to_resample():
    rng = np.random.default_rng(2)
    scores = {"learner": rng.normal(10, 2, (3, 20)), "planner": rng.normal(9, 1, (1, 20))}
    iqm = reliable.aggregate_iqm
    points, cis = reliable.get_interval_estimates(scores, iqm, reps=REPS, seed=3)
    again = reliable.get_interval_estimates(scores, iqm, reps=REPS, seed=3)[1]
    other = reliable.get_interval_estimates(scores, iqm, reps=REPS, seed=4)[1]
    assert all(np.array_equal(cis[k], again[k]) for k in scores)  # reproducible
    assert not np.array_equal(cis["learner"], other["learner"])  # and the seed matters
    assert cis["learner"][0] < points["learner"] < cis["learner"][1]
    assert cis["planner"][0] == cis["planner"][1] == pytest.approx(points["planner"])  # one run: its value
    alone = reliable.get_interval_estimates({"planner": scores["planner"]}, iqm, reps=REPS, seed=3)[1]
    assert np.array_equal(alone["planner"], cis["planner"])  # a row's interval does not depend on the other rows
    above = {"x": [scores["learner"] + 100, scores["planner"]]}
    poi, poi_ci = reliable.get_interval_estimates(above, reliable.probability_of_improvement, reps=REPS)
    assert poi["x"] == 1.0 and list(poi_ci["x"]) == [1.0, 1.0]


def test_the_bootstrap_is_rliables():
    """The same intervals as ``rliable.library.get_interval_estimates`` after ``np.random.seed``, where it runs
    (rliable 1.2.0's bootstrap needs arch < 8, which does not import with pandas >= 3)."""
    try:
        from rliable import library, metrics

        library.get_interval_estimates({"probe": np.ones((2, 2))}, lambda s: np.array([s.mean()]), reps=2)
    except Exception as err:  # noqa: BLE001 - arch < 8 with pandas 3, or arch >= 8: TypeErrors
        pytest.skip(f"rliable.library does not run here: {err!r}")
    rng = np.random.default_rng(5)
    x, y = rng.normal(0, 1, (3, 8)), rng.normal(0, 1, (2, 8))
    ours = reliable.get_interval_estimates(
        {"x": x}, lambda s: np.stack([reliable.aggregate_iqm(s), reliable.aggregate_mean(s)], -1), reps=REPS, seed=7
    )
    np.random.seed(7)
    theirs = library.get_interval_estimates(
        {"x": x}, lambda s: np.array([metrics.aggregate_iqm(s), metrics.aggregate_mean(s)]), reps=REPS
    )
    np.testing.assert_allclose(ours[0]["x"], theirs[0]["x"])
    np.testing.assert_allclose(ours[1]["x"], theirs[1]["x"])
    ours = reliable.get_interval_estimates({"xy": [x, y]}, reliable.probability_of_improvement, reps=REPS, seed=8)
    np.random.seed(8)
    theirs = library.get_interval_estimates(
        {"xy": [x, y]}, lambda a, b: np.array([metrics.probability_of_improvement(a, b)]), reps=REPS
    )
    np.testing.assert_allclose(ours[1]["xy"], theirs[1]["xy"][:, 0])


def _fake_protocol(out, layouts=(1000, 1001, 1002)):
    """An output folder with cached evaluations: MAPPO seeds 1 and 2 (fake models), greedy_entropy and random."""
    done = {"mappo": [TrainJob("mappo", s, 100, str(out), 10) for s in (1, 2)]}
    ev = Evaluations(done, [1, 2], len(layouts), layouts[0], str(out))

    def cache(job: EvalJob, rewards, digest=None):
        episodes = [{"seed": s, "episode_reward": r, "coverage_rate": r / 100} for s, r in zip(layouts, rewards)]
        path = job.prefix + ".json"
        (out / "eval").mkdir(parents=True, exist_ok=True)
        with open(path, "w") as f:  # episodes out of order: the matrix's columns go by episode seed
            cached = {"algo": job.algo, "model_sha256": digest, "episodes": job.episodes, "seed": job.eval_seed}
            json.dump(cached | {"per_episode": episodes[::-1]}, f)

    for job, rewards in zip(done["mappo"], ([10.0, 20.0, 30.0], [11.0, 21.0, 31.0])):
        model = out / "runs" / f"seed_{job.seed}" / "mappo" / "METS-v1_1" / "METS-v1.zip"
        model.parent.mkdir(parents=True)
        model.write_bytes(f"model {job.seed}".encode())
        cache(ev.job("mappo", job), rewards, hashlib.sha256(model.read_bytes()).hexdigest())
    cache(ev.job("greedy_entropy"), [15.0, 25.0, 35.0])
    cache(ev.job("random"), [1.0, 2.0, 3.0])
    return ev


def test_score_matrices_from_the_cached_evaluations(tmp_path):
    ev = _fake_protocol(tmp_path)
    scores = reliable.score_matrices(ev, ["mappo", "iql"], ["random", "greedy_entropy"])
    assert list(scores) == ["mappo", "random", "greedy_entropy"]  # a learner without finished seeds is left out
    np.testing.assert_array_equal(scores["mappo"], [[10, 20, 30], [11, 21, 31]])  # seeds × layouts
    np.testing.assert_array_equal(scores["greedy_entropy"], [[15, 25, 35]])  # a planner: one run
    np.testing.assert_allclose(reliable.score_matrices(ev, ["mappo"], [], "coverage_rate")["mappo"][1], [0.11, 0.21, 0.31])
    with open(ev.job("random").prefix + ".json") as f:
        other = json.load(f)
    other["per_episode"][0]["seed"] = 999
    with pytest.raises(ValueError, match="same test layouts"):
        reliable.score_matrix([ev.of("greedy_entropy"), other])


def test_the_table_and_the_figure(tmp_path):
    ev = _fake_protocol(tmp_path)
    tables, figures = reliable.paper_reliable(ev, ["mappo"], ["random", "greedy_entropy"], str(tmp_path), reps=REPS)
    files = tables[0].write(str(tmp_path / "tables"))
    assert [f.rsplit("/", 1)[1] for f in files] == ["table2_rliable.md", "table2_rliable.csv"]
    with open(tmp_path / "tables" / "table2_rliable.csv") as f:
        rows = {r["algorithms"]: r for r in csv.DictReader(f)}
    assert list(rows) == ["MAPPO", "random (planner)", "greedy_entropy (planner)"] and rows["MAPPO"]["runs"] == "2"
    assert float(rows["MAPPO"]["mean"]) == pytest.approx(20.5) and float(rows["MAPPO"]["poi_greedy_entropy"]) == 0.0
    assert float(rows["greedy_entropy (planner)"]["poi_mappo"]) == 1.0 and rows["MAPPO"]["poi_mappo"] == "nan"
    assert float(rows["random (planner)"]["iqm_low"]) == float(rows["random (planner)"]["iqm_high"]) == 2.0
    md = (tmp_path / "tables" / "table2_rliable.md").read_text()
    assert "| IQM [95% CI] | Mean [95% CI] | P(improvement over greedy_entropy) [95% CI] | P(improvement over MAPPO)" in md
    assert "| greedy_entropy (planner) | 1 | 25.00 [25.00, 25.00] | 25.00 [25.00, 25.00] | — | 1.00 [1.00, 1.00] |" in md
    png = (tmp_path / "figures" / "performance_profile.png").read_bytes()
    width = struct.unpack(">I", png[16:20])[0]
    assert figures == [str(tmp_path / "figures" / "performance_profile.png")] and png[:4] == b"\x89PNG"
    assert width == 900  # readable as it is at 900 px: its text of 10 pt and more is not scaled down


def test_the_performance_profile_figure():
    taus = np.linspace(0, 3, 7)
    profiles, cis = reliable.create_performance_profile({"A": np.array([[1.0, 2.0]]), "B": np.array([[0.5, 2.5]])}, taus, 50)
    np.testing.assert_allclose(profiles["A"], [1, 1, 0.5, 0.5, 0, 0, 0])
    fig = reliable.plot_performance_profiles(profiles, cis, taus, dashed=["B"])
    ax = fig.axes[0]
    assert ax.get_xlabel() == "episode reward τ" and ax.get_ylabel() == "fraction of runs with score > τ"
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["A", "B"]
    fig.draw_without_rendering()  # the constrained layout: the legend beside the axes, outside the data
    assert fig.legends[0].get_window_extent().x0 > ax.get_window_extent().x1
    assert [line.get_linestyle() for line in ax.get_lines()] == ["-", "--"]
    sizes = [ax.xaxis.label.get_size(), *(t.get_fontsize() for t in fig.legends[0].get_texts())]
    sizes += [t.get_fontsize() for t in ax.get_xticklabels()]
    assert min(sizes) >= 10


def test_without_rliable_the_error_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "rliable.metrics", None)  # as if rliable were not installed
    with pytest.raises(ImportError, match=r"pip install 'sb3_mets\[experiments\]'"):
        reliable.aggregate_iqm(np.ones((2, 2)))


@pytest.mark.slow
def test_import_sb3_mets_needs_no_rliable():
    code = "import sys, sb3_mets, sb3_mets.experiments; print('rliable' in sys.modules, 'torch' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split() == [
        "False",
        "False",
    ]
