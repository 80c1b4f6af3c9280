"""The generalization protocol: ego_mappo trained and flown on every cell of the grid beside the planners, a
flat-observation learner only where its observation allows, the tables and the figure written, and a second
run resumed from what the first left."""

from __future__ import annotations

import csv
import hashlib
import json

import pytest

from sb3_mets.experiments.generalize import GRID
from sb3_mets.experiments.jobs import TrainJob, run_jobs

TINY = ["n_envs:7", "n_steps:10", "batch_size:350", "n_epochs:1", "critic_epochs:1", "imitation_timesteps:0"]
FLAT_CELLS = {"default", "100 steps", "5 targets", "15 targets"}  # 3 UAVs on the 20 x 20 map


def test_the_grid_is_the_protocols():
    assert GRID["map 30"] == {"grid_size": (30, 30), "n_targets": 22, "n_obstacles": 34, "max_steps": 75}
    assert GRID["map 15"] == {"grid_size": (15, 15), "n_targets": 6, "n_obstacles": 8, "max_steps": 38}
    assert GRID["6 UAVs, map 30"] == {"n_uavs": 6, **GRID["map 30"]} and len(GRID) == 11


@pytest.mark.slow
def test_generalize_trains_flies_the_grid_and_resumes(run_cli, tmp_path):
    out = tmp_path / "gen"
    flat = TrainJob("mappo", 1, 600, str(out), 600, 1, ("n_envs:2", "n_steps:50", "batch_size:300", "n_epochs:1"))
    assert not run_jobs([flat], 1, None, lambda line: None)[1]
    args = ["generalize", "--budget", "700", "--seeds", "1", "--episodes", "2", "--planners", "greedy_entropy"]
    args += ["--latency-calls", "3"]
    code, out_text, err = run_cli("sb3_mets.experiments.__main__", *args, "--out", str(out), "-params", *TINY)
    assert code == 0, err + out_text
    assert (out / "runs" / "seed_1" / "ego_mappo" / "METS-v1_1" / "done.json").is_file()
    assert (out / "ego_mappo" / "METS-v1_1").is_symlink()
    layouts = "_2episodes_from1000"  # not the test layouts: the files are named for them
    with open(out / "tables" / f"generalize_episode_reward{layouts}.csv") as f:
        rows = {r["algorithms"]: r for r in csv.DictReader(f)}
    assert set(rows) == {"EGO-MAPPO", "MAPPO", "greedy_entropy (planner)"}
    assert all(rows["EGO-MAPPO"][cell] not in ("", "nan") for cell in GRID)
    assert {cell for cell in GRID if rows["MAPPO"][cell] not in ("", "nan")} == FLAT_CELLS
    assert "| — |" in (out / "tables" / f"generalize_episode_reward{layouts}.md").read_text()
    with open(out / "tables" / f"generalize_improvement{layouts}.csv") as f:
        improvement = {r["algorithms"]: r for r in csv.DictReader(f)}
    low, point, high = (float(improvement["EGO-MAPPO"][k]) for k in ("grid_low", "grid", "grid_high"))
    assert 0.0 <= low <= point <= high <= 1.0
    assert (out / "figures" / f"generalize_reward_difference{layouts}.png").stat().st_size > 10_000
    with open(out / "generalize_decision_times.json") as f:
        timed = {(r["n_uavs"], r["grid"]) for r in json.load(f)}  # Fig. 11's cases in the ranges 2..8 x 15..40
    assert timed == {*((u, 20) for u in range(3, 9)), (3, 30), (3, 40)}
    assert (out / "figures" / "generalize_decision_time.png").is_file()
    evaluations = sorted(p.name for p in (out / "eval").glob("*.json"))
    assert f"greedy_entropy_grid_size30x30_max_steps75_n_obstacles34_n_targets22_n_uavs6{layouts}.json" in evaluations

    code, out_text, err = run_cli("sb3_mets.experiments.__main__", *args, "--out", str(out), "--no-train")
    assert code == 0 and "trainings of" not in out_text  # no training; the cached evaluations read back
    assert sorted(p.name for p in (out / "eval").glob("*.json")) == evaluations
    assert not (out / "tables" / "generalize_episode_reward.md").exists()  # the test layouts' name is left free


def test_the_decision_times_are_cached_for_the_model_timed_only(tmp_path):
    from sb3_mets.experiments.paper import decision_times

    timed = []

    def time_case(n_uavs, grid, tmp, onnx):
        timed.append((n_uavs, grid))
        return {"ms_per_uav": 0.1 * n_uavs}

    model, path = tmp_path / "model.zip", str(tmp_path / "times.json")
    model.write_bytes(b"one model")
    first = decision_times(path, [(3, 20), (4, 20)], time_case, "timing", print, model=str(model))
    assert decision_times(path, [(3, 20), (4, 20)], time_case, "timing", print, model=str(model)) == first
    assert len(timed) == 2  # the same model: read from the cache
    model.write_bytes(b"another model")
    decision_times(path, [(3, 20), (4, 20)], time_case, "timing", print, model=str(model))
    assert len(timed) == 4  # another model: timed again
    with open(path) as f:
        assert {row["model_sha256"] for row in json.load(f)} == {hashlib.sha256(b"another model").hexdigest()}
