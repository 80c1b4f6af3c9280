"""The evaluation CLI: Table 2's metrics as CSV and JSON, for a saved model and for each planner."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from sb3_mets.envs import METRIC_KEYS, build_vec_env

#: one pytest-xdist worker runs this module (with --dist loadgroup), so its module fixture is built once
pytestmark = pytest.mark.xdist_group("test_evaluate")

SUMMARY = ["metric", "mean", "std", "ci95", "episodes"]


def _evaluate(*args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "sb3_mets.evaluate", *args], capture_output=True, text=True, cwd=cwd, timeout=300
    )


def _check_files(prefix, episodes, seed):
    with open(f"{prefix}.csv") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == SUMMARY and [r["metric"] for r in rows] == list(METRIC_KEYS)
    assert all(int(r["episodes"]) == episodes for r in rows)
    with open(f"{prefix}_episodes.csv") as f:
        per = list(csv.DictReader(f))
    assert list(per[0]) == ["episode", "seed", *METRIC_KEYS] and [int(r["seed"]) for r in per] == list(
        range(seed, seed + episodes)
    )
    with open(f"{prefix}.json") as f:
        data = json.load(f)
    assert set(data["summary"]) == set(METRIC_KEYS) and len(data["per_episode"]) == episodes
    for r in rows:  # the summary is the episodes' mean
        values = [float(p[r["metric"]]) for p in per]
        assert float(r["mean"]) == pytest.approx(sum(values) / len(values))
        assert data["summary"][r["metric"]]["mean"] == pytest.approx(float(r["mean"]))
    return rows, data


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory):
    from sb3_mets.mappo import MAPPO

    folder = tmp_path_factory.mktemp("model")
    venv = build_vec_env(2, seed=0, obs_type="dict", agent_id=True, max_steps=20)
    model = MAPPO("MAPPOPolicy", venv, n_steps=20, batch_size=120, n_epochs=1, seed=0).learn(240)
    model.save(folder / "tiny.zip")
    return folder / "tiny.zip"


def test_evaluate_a_saved_model_is_deterministic(tiny_model, tmp_path, run_cli):
    args = ["--algo", "mappo", "--model", str(tiny_model), "--episodes", "3", "--seed", "7"]
    code, out, err = run_cli("sb3_mets.evaluate", *args, "--out", "a/run")
    assert code == 0, err
    assert "coverage_rate" in out and "first_searches" in out
    rows, data = _check_files(tmp_path / "a" / "run", 3, 7)
    assert data["env_kwargs"]["max_steps"] == 20 and data["deterministic"] is True  # the model's scenario
    assert run_cli("sb3_mets.evaluate", *args, "--out", "b/run")[0] == 0
    with open(tmp_path / "a" / "run_episodes.csv") as fa, open(tmp_path / "b" / "run_episodes.csv") as fb:
        assert fa.read() == fb.read()
    # the scenario can be changed for a generalization test
    code, _, err = run_cli("sb3_mets.evaluate", *args, "--env-kwargs", "max_steps:30", "n_targets:5")
    assert code == 0, err
    prefix = tmp_path / "evaluation" / f"mappo_{tiny_model.parent.name}_seed7_max_steps30_n_targets5"
    _, data = _check_files(prefix, 3, 7)
    assert not list(tiny_model.parent.glob("evaluation*"))  # nothing written beside the model
    assert data["summary"]["length"]["mean"] == 30 and data["env_kwargs"]["n_targets"] == 5


def test_evaluate_with_the_collision_breakdown_gives_the_same_episodes(tiny_model, tmp_path, run_cli):
    """``--collisions`` flies the episodes once, through the PettingZoo env: the metrics are those of the plain
    evaluation (the batched VecEnv's), and the breakdown's total is their collisions."""
    args = ["--algo", "mappo", "--model", str(tiny_model), "--episodes", "3", "--seed", "7"]
    plain = run_cli("sb3_mets.evaluate", *args, "--out", "plain/run")
    split = run_cli("sb3_mets.evaluate", *args, "--out", "split/run", "--collisions")
    assert plain[0] == 0 and split[0] == 0, plain[2] + split[2]
    assert "collisions per episode, by kind: collisions" in split[1]
    with open(tmp_path / "plain" / "run_episodes.csv") as fa, open(tmp_path / "split" / "run_episodes.csv") as fb:
        assert fa.read() == fb.read()
    _, data = _check_files(tmp_path / "split" / "run", 3, 7)
    assert data["collision_breakdown"]["collisions"] == pytest.approx(data["summary"]["collisions"]["mean"])


@pytest.mark.parametrize("planner", ["random", "lawnmower", "greedy_entropy"])
def test_evaluate_planners(planner, tmp_path, run_cli):
    code, _, err = run_cli("sb3_mets.evaluate", "--algo", planner, "--episodes", "2", "--seed", "3")
    assert code == 0, err
    _check_files(tmp_path / "evaluation" / f"{planner}_seed3", 2, 3)


def test_evaluate_bad_input(run_cli):
    code, _, err = run_cli("sb3_mets.evaluate", "--algo", "mappo", "--model", "missing.zip")
    assert code == 2 and "No model file 'missing.zip'" in err and "Traceback" not in err
    code, _, err = run_cli("sb3_mets.evaluate", "--algo", "lawnmower", "--env-kwargs", "n_uavs:0")
    assert code == 2 and "n_uavs" in err and "Traceback" not in err
    code, _, err = run_cli("sb3_mets.evaluate", "--algo", "nope")
    assert code == 2 and "allowed" in err


def test_fly_seeds_episode_i_with_seed_plus_i_whatever_the_batch():
    from sb3_mets.runs.evaluation import flights as runs
    from sb3_mets.runs.evaluation.flights import fly
    from sb3_mets.runs.evaluation.policies import load_policy
    from sb3_mets.runs.evaluation.stats import summary_rows

    planner, kwargs = load_policy("greedy_entropy", None, {"max_steps": 15})
    together = fly(planner, kwargs, 3, seed=40)
    alone = [fly(planner, kwargs, 1, seed=40 + i)[0] for i in range(3)]
    assert together == alone and len({r["episode_reward"] for r in together}) > 1
    old, runs.MAX_COPIES = runs.MAX_COPIES, 2  # in batches of 2 copies: the same episodes
    try:
        assert fly(planner, kwargs, 3, seed=40) == together
    finally:
        runs.MAX_COPIES = old
    rows = {r["metric"]: r for r in summary_rows(together)}
    assert rows["length"]["mean"] == 15 and rows["length"]["std"] == 0 and rows["length"]["episodes"] == 3


def test_reading_a_shipped_agent_writes_nothing_into_it(tmp_path, monkeypatch, capsys):
    """evaluate, enjoy and export of a model in trained_agents/ write into the user's folder (the current one,
    or --out / --gif), never beside the model: the shipped folder stays as it was checked out."""
    from sb3_mets import enjoy, evaluate, export

    def _digest(folder):
        return {p: p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}

    shipped = Path(__file__).resolve().parent.parent / "trained_agents"
    run = shipped / "runs" / "seed_1" / "mappo"
    if not (run / "METS-v1_1" / "METS-v1.zip").is_file():
        pytest.skip("no shipped mappo model in this checkout")
    before = _digest(run)
    monkeypatch.chdir(tmp_path)
    pick = ["--algo", "mappo", "-f", str(shipped), "--exp-id", "1"]
    assert evaluate.main([*pick, "--episodes", "1"]) == 0
    assert enjoy.main([*pick, "--episodes", "1", "--gif", "flight.gif", "--env-kwargs", "max_steps:5"]) == 0  # 6 frames
    assert export.main([*pick, "--check", "50"]) == 0
    assert _digest(run) == before
    written = sorted(p.name for p in (tmp_path / "evaluation").iterdir())
    assert written == ["mappo_METS-v1_1_seed0.csv", "mappo_METS-v1_1_seed0.json", "mappo_METS-v1_1_seed0_episodes.csv"]
    assert (tmp_path / "flight.gif").is_file() and (tmp_path / "actor.onnx").is_file()
