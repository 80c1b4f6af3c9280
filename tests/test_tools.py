"""The demo and benchmark entry points, run as a user runs them."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from sb3_mets.envs import METRIC_KEYS


def _run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True, cwd=cwd, timeout=300)


def test_demo_prints_metrics_and_writes_picture(run_cli, tmp_path):
    out = tmp_path / "demo"
    code, stdout, err = run_cli("sb3_mets.demo", "--episodes", "2", "--seed", "3", "--out", str(out))
    assert code == 0, err
    for key in METRIC_KEYS:
        assert key in stdout
    import matplotlib.image

    img = matplotlib.image.imread(out / "final_state.png")
    assert img.ndim == 3 and img.shape[0] > 200
    with open(out / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 and float(rows[0]["coverage_rate"]) > 0.3  # greedy covers much of the map


def test_demo_is_reproducible_and_planner_beats_random(tmp_path):
    from sb3_mets.demo import run

    a = run("greedy_entropy", 2, 11, str(tmp_path / "a"), {})
    b = run("greedy_entropy", 2, 11, str(tmp_path / "b"), {})
    r = run("random", 2, 11, str(tmp_path / "r"), {})
    assert a == b
    assert np.mean([m["coverage_rate"] for m in a]) > np.mean([m["coverage_rate"] for m in r]) + 0.3
    assert np.mean([m["collisions"] for m in a]) < np.mean([m["collisions"] for m in r])


def test_demo_bad_scenario_value_is_a_clear_error(run_cli):
    code, _, err = run_cli("sb3_mets.demo", "--episodes", "1", "--out", ".", "--env-kwargs", "sensor_p:1.5")
    assert code == 2 and "sensor_p=1.5 is invalid" in err and "Traceback" not in err
    code, _, err = run_cli("sb3_mets.demo", "--episodes", "1", "--out", ".", "--env-kwargs", "n_uavs")
    assert code == 2 and "key:value" in err


@pytest.mark.slow
def test_benchmark_env_prints_and_writes_json(tmp_path):
    path = tmp_path / "bench.json"
    proc = _run("sb3_mets.benchmark", "env", "--seconds", "0.05", "--repeats", "2", "--json", str(path))
    assert proc.returncode == 0, proc.stderr
    assert "agent-steps/s" in proc.stdout and "cores" in proc.stdout and "supersuit" in proc.stdout
    data = json.loads(path.read_text())
    rows = data["results"]
    assert [(r["path"], r["copies"]) for r in rows] == [
        ("pettingzoo", 1),
        ("supersuit", 1),
        ("supersuit", 16),
        ("supersuit", 64),
        ("native", 1),
        ("native", 16),
        ("native", 64),
        ("native", 256),
    ]
    assert rows[-1]["rss_mb"] > rows[-1]["rss_imports_mb"] > 0
    assert 0 < rows[-1]["rss_batch_mb"] < rows[-1]["rss_imports_mb"]  # the env without SB3 imports no torch
    assert all(r["agent_steps_per_s"] > 0 and len(r["repeats"]) == 2 for r in rows)
    assert data["machine"]["cpu_count"] == os.cpu_count()


@pytest.mark.slow
def test_benchmark_train_and_latency_functions(tmp_path):
    from sb3_mets.benchmarks.measure import bench_ego_latency, bench_latency
    from sb3_mets.benchmarks.train import bench_train

    parts = []
    median, rates = bench_train("mappo", repeats=1, rollouts=1, parts=parts)
    assert median > 0 and len(rates) == 1
    ((total, env_seconds),) = parts  # the env's share of the run, timed around the VecEnv's step
    assert 0 < env_seconds < total
    seconds = bench_latency(4, 12, calls=20, tmpdir=str(tmp_path))
    onnx_seconds = bench_latency(4, 12, calls=20, tmpdir=str(tmp_path), onnx=True)
    assert onnx_seconds > 0 and seconds > 0  # figures for the benchmark to print; not timed assertions
    decision, observation = bench_ego_latency(8, 40, calls=5, tmpdir=str(tmp_path))
    assert decision > 0 and observation > 0 and (tmp_path / "ego_8_40.zip").is_file()


def test_train_benchmark_alternates_the_vec_envs_and_pairs_their_runs(monkeypatch, capsys):
    """A drift of the machine's speed must touch both VecEnvs alike: their runs alternate, and the ratio is also
    taken per pair of neighbouring runs."""
    import sb3_mets.benchmarks.train as bench

    calls = []

    def fake_run(algo, seed, rollouts, kind, hyperparams=None):
        assert hyperparams == {"critic_epochs": 2}  # -params reach every run
        calls.append((seed, kind))
        rate = (2000.0 if kind == "native" else 1000.0) * (1 + seed)  # the machine speeds up over time
        return rate, 9600 / rate, 0.1

    monkeypatch.setattr(bench, "_train_run", fake_run)
    rows = bench.run_train_benchmarks({}, 1.0, 3, algos=("mappo",), hyperparams={"critic_epochs": 2})
    assert calls == [(r, kind) for r in range(4) for kind in ("supersuit", "native")]  # warm-ups first
    ss, nat = rows
    assert ss["repeats"] == [2000.0, 3000.0, 4000.0] and nat["speedup_pairs"] == [2.0, 2.0, 2.0]
    assert "per pair of neighbouring runs: median 2.00x, 2.00-2.00x" in capsys.readouterr().out
    hp = bench._zoo_hyperparams("ets_mappo", {"critic_epochs": 2, "n_envs": 4})  # -params over the zoo config
    assert hp["critic_epochs"] == 2 and hp["n_envs"] == 4 and hp["n_epochs"] == 5 and "n_timesteps" not in hp


def test_train_benchmark_times_a_ranges_learner_on_its_ranges_and_on_the_default_scenario(monkeypatch, capsys):
    import sb3_mets.benchmarks.train as bench

    calls = []

    def fake_run(algo, seed, rollouts, kind, hyperparams=None):
        ranges = ((hyperparams or {}).get("env_kwargs") or {"scenario_ranges": "the config's"})["scenario_ranges"]
        calls.append((algo, kind, ranges is not None))
        return (1000.0 if algo == "ego_mappo" else 1600.0), 1.0, 0.5

    monkeypatch.setattr(bench, "_train_run", fake_run)
    rows = bench.run_train_benchmarks({}, 1.0, 1, algos=("stee_mappo_masked", "ego_mappo"))
    assert [r["path"] for r in rows] == [
        "stee_mappo_masked/supersuit",
        "stee_mappo_masked/native",
        "ego_mappo/native/ranges",
        "ego_mappo/native/default scenario",
    ]
    assert ("ego_mappo", "supersuit", True) not in calls and ("ego_mappo", "native", False) in calls
    assert "ego_mappo on the default scenario / stee_mappo_masked: 0.62x" in capsys.readouterr().out


def test_benchmark_rejects_unknown_algo(run_cli):
    code, _, err = run_cli("sb3_mets.benchmark", "train", "--algo", "dqn")
    assert code == 2 and "--algo 'dqn' is unknown" in err


def test_lawnmower_paths_cover_the_map_and_it_flies_them():
    from sb3_mets.envs import METSConfig, build_vec_env
    from sb3_mets.envs.geometry import GridGeometry
    from sb3_mets.heuristics import Lawnmower
    from sb3_mets.heuristics.lawnmower import lawnmower_paths

    for grid, uavs, radius in (((20, 20), 3, 2.0), ((13, 7), 2, 1.0), ((9, 9), 4, 0.0)):
        paths = lawnmower_paths(grid, uavs, radius)
        assert len(paths) == uavs
        disc = GridGeometry(METSConfig(grid_size=grid, n_uavs=uavs, detect_radius=radius, n_obstacles=0)).scan_disc
        covered = {int(c) for path in paths for x, y in path for c in disc[x * grid[1] + y]}
        assert set(range(grid[0] * grid[1])) <= covered  # every cell falls in some footprint
    venv = build_vec_env(2, seed=1000, max_steps=120)
    planner = Lawnmower(venv)
    obs = venv.reset()
    for _ in range(120):
        actions, _ = planner.predict(obs)
        obs, _, dones, infos = venv.step(actions)
    assert dones.all() and infos[0]["coverage_rate"] == 1.0  # the whole sweep fits in 120 steps
    obs, _, _, _ = venv.step(planner.predict(obs)[0])  # a new episode restarts the sweep
    assert (planner._progress <= 2).all()


@pytest.mark.slow
def test_soak_runs_the_episodes_and_samples_memory():
    from sb3_mets.benchmarks.soak import soak

    row = soak({"max_steps": 5}, episodes=200, copies=10, samples=4)
    assert row["episodes"] >= 200 and len(row["rss_mb"]) == 4 and all(m > 0 for m in row["rss_mb"])
    proc = _run("sb3_mets.benchmark", "soak", "--episodes", "0")
    assert proc.returncode == 2 and "--episodes 0 is invalid" in proc.stderr


def test_the_memory_probe_measures_the_env_without_torch():
    """The env benchmark's memory probe is a module of its own that loads only the env layer for the env without
    SB3, so that its figure is the env's; it prints one JSON line of both memories."""
    code = (
        "import sys; from sb3_mets.benchmarks.memory_probe import probe; "
        "row = probe(4, {'max_steps': 5}, 'batch', steps=20); print(sorted(row), 'torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "['rss_imports_mb', 'rss_mb'] False"
    proc = subprocess.run(
        [sys.executable, "-m", "sb3_mets.benchmarks.memory_probe", "4", '{"max_steps": 5}', "sb3"],
        capture_output=True,
        text=True,
        check=True,
    )
    row = json.loads(proc.stdout.strip().splitlines()[-1])
    assert row["rss_mb"] >= row["rss_imports_mb"] > 0


def test_policy_kwargs_strings_are_read_without_eval():
    from sb3_mets.runs import RunError
    from sb3_mets.runs.folders.values import parse_policy_kwargs

    assert parse_policy_kwargs("dict(net_arch=[64, 64], mixer_embed_dim=32)") == {"net_arch": [64, 64], "mixer_embed_dim": 32}
    assert parse_policy_kwargs("{'net_arch': [32]}") == {"net_arch": [32]}
    for text in ("dict(net_arch=__import__('os').getcwd())", "[1, 2]", "dict(**x)"):
        with pytest.raises(RunError, match="policy_kwargs"):
            parse_policy_kwargs(text)


def test_key_value_items_keep_a_dict_string_whose_colons_are_not_yaml():
    from sb3_mets.runs.folders.values import parse_env_kwargs, parse_policy_kwargs

    text = "dict(net_arch=[64, 64], critic_extractor_kwargs={'pool': 1})"
    items = parse_env_kwargs([f"policy_kwargs:{text}", "gcla:True", "grid:[30, 30]", "sched:lin_5e-4", "m:{a: 1}"])
    assert items == {"policy_kwargs": text, "gcla": True, "grid": [30, 30], "sched": "lin_5e-4", "m": {"a": 1}}
    assert parse_policy_kwargs(items["policy_kwargs"]) == {"net_arch": [64, 64], "critic_extractor_kwargs": {"pool": 1}}
