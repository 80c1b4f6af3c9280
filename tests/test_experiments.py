"""The paper's protocol end to end with a tiny budget: every table and figure, and resuming reuses the models."""

from __future__ import annotations

import csv
import hashlib
import json
import os
import shutil
import subprocess
import sys

import pytest

#: one pytest-xdist worker runs this module (with --dist loadgroup), so its module fixture is built once
pytestmark = pytest.mark.xdist_group("test_experiments")

TABLES = ["table2", "table2_seeds", "table2_per_seed", "table3", "table3_seeds", "table4", "table4_seeds", "table5"]
TABLES += ["table6", "table6_seeds"]
FIGURES = ["fig8_reward", "fig9_metrics", "fig10_snapshots", "fig11_decision_time", "fig12_ablation_reward"]
ARGS = ["--budget", "600", "--seeds", "1", "--algos", "mappo", "iql", "--episodes", "2", "--eval-freq", "300"]
ARGS += ["--eval-episodes", "1", "--latency-calls", "5", "--planners", "lawnmower", "-params", "n_envs:2"]


def _paper(out, *extra):
    cmd = [sys.executable, "-m", "sb3_mets.experiments", "paper", *ARGS, "--out", str(out), *extra]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=900)


@pytest.fixture(scope="module")
def protocol(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper") / "out"
    proc = _paper(out)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return out, proc


@pytest.mark.slow
def test_every_table_and_figure(protocol):
    out, proc = protocol
    for name in TABLES:
        assert (out / "tables" / f"{name}.md").is_file() and (out / "tables" / f"{name}.csv").is_file(), name
    for name in FIGURES:
        path = out / "figures" / f"{name}.png"
        assert path.is_file() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    with open(out / "tables" / "table2.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["algorithms"] for r in rows] == ["IQL", "MAPPO", "lawnmower (planner)"]  # the paper's order, planners last
    assert {"episode_reward", "coverage_rate", "collisions", "first_searches", "searches_again"} <= set(rows[0])
    with open(out / "eval" / "mappo_seed1_default_2episodes_from1000.json") as f:  # the table shows the evaluation's figures
        evaluation = json.load(f)
    assert float(rows[1]["coverage_rate"]) == pytest.approx(evaluation["summary"]["coverage_rate"]["mean"])
    # beside each cell, the paper's Table 2 value where the paper has the row (none for a planner)
    assert [r["episode_reward_paper"] for r in rows] == ["24.85", "88.86", ""] and rows[1]["collisions_paper"] == "5.12"
    mappo_line = next(line for line in (out / "tables" / "table2.md").read_text().splitlines() if "| MAPPO |" in line)
    assert f"{evaluation['summary']['coverage_rate']['mean']:.2f} ± " in mappo_line and "(0.82)" in mappo_line
    with open(out / "tables" / "table2_per_seed.csv") as f:  # each seed's model in a row of its own
        per_seed = {(r["algorithms"], r["seed"]): r for r in csv.DictReader(f)}
    assert list(per_seed) == [("IQL", "1"), ("MAPPO", "1")]
    assert float(per_seed["MAPPO", "1"]["coverage_rate"]) == pytest.approx(evaluation["summary"]["coverage_rate"]["mean"])
    with open(out / "tables" / "table3.csv") as f:
        t3 = list(csv.DictReader(f))
    assert [int(r["time_steps"]) for r in t3 if r["algorithms"] == "MAPPO"] == [50, 60, 80, 100]
    lengths = [
        json.load(open(out / "eval" / f"mappo_seed1_max_steps{m}_2episodes_from1000.json"))["summary"]["length"]["mean"]
        for m in (60, 100)
    ]
    assert lengths == [60, 100]  # the generalization episodes really are longer
    with open(out / "tables" / "table3_seeds.csv") as f:  # over the seeds (here one): each seed's evaluation
        t3s = {r["time_steps"]: r for r in csv.DictReader(f) if r["algorithms"] == "MAPPO"}
    assert list(t3s) == ["50", "60", "80", "100"] and t3s["100"]["seeds"] == "1"
    with open(out / "eval" / "mappo_seed1_max_steps100_2episodes_from1000.json") as f:
        reward = json.load(f)["summary"]["episode_reward"]["mean"]
    assert float(t3s["100"]["episode_reward"]) == pytest.approx(reward) and t3s["100"]["episode_reward_paper"] == ""
    with open(out / "tables" / "table4.csv") as f:
        assert [int(r["target_numbers"]) for r in csv.DictReader(f) if r["algorithms"] == "IQL"] == [5, 10, 15]
    with open(out / "tables" / "table4_seeds.csv") as f:
        assert [r["algorithms"] for r in csv.DictReader(f)] == ["IQL"] * 3 + ["MAPPO"] * 3  # no planner rows
    assert "MAPPO | × | ×" in (out / "tables" / "table5.md").read_text()
    runs = json.loads((out / "protocol_runs.json").read_text())  # the training phase's own wall time
    assert len(runs) == 1 and runs[0]["workers"] == 1 and runs[0]["seconds"] > 0 and runs[0]["algos"] == ["mappo", "iql"]
    with open(out / "tables" / "training_time.csv") as f:
        times = {r["algorithms"]: r for r in csv.DictReader(f)}
    assert float(times["the protocol's wall time"]["minutes"]) == pytest.approx(runs[0]["seconds"] / 60)
    assert float(times["all trainings"]["minutes"]) <= float(times["the protocol's wall time"]["minutes"])  # one worker
    report = (out / "report.md").read_text()
    assert "Table 2" in report and "Every training also had `-params n_envs:2`" in report  # the rows' non-zoo values


@pytest.mark.slow
def test_a_second_run_reuses_the_trainings(protocol):
    out, _ = protocol
    model = out / "runs" / "seed_1" / "mappo" / "METS-v1_1" / "METS-v1.zip"
    before = os.stat(model).st_mtime_ns
    proc = _paper(out)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "reused: mappo seed 1" in proc.stdout and "reused: iql seed 1" in proc.stdout
    assert os.stat(model).st_mtime_ns == before
    assert len(json.loads((out / "protocol_runs.json").read_text())) == 2  # each run's training phase is recorded


@pytest.mark.slow
def test_a_finished_run_of_another_budget_is_neither_reused_nor_overwritten(protocol, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(protocol[0], out, symlinks=True)
    model = out / "runs" / "seed_1" / "mappo" / "METS-v1_1" / "METS-v1.zip"
    before = os.stat(model).st_mtime_ns
    proc = _paper(out, "--budget", "900")
    assert proc.returncode != 0
    assert "mappo seed 1: the finished run in" in proc.stdout + proc.stderr
    assert "trained 600 agent-steps, not the 900 asked; allowed: --budget 600" in proc.stdout + proc.stderr
    assert os.stat(model).st_mtime_ns == before


@pytest.mark.slow
def test_a_crashed_training_is_redone(protocol, tmp_path):
    out, _ = protocol
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    run = copy / "runs" / "seed_1" / "iql" / "METS-v1_1"
    os.remove(run / "done.json")  # as if it had crashed before saving a model
    os.remove(run / "METS-v1.zip")
    proc = _paper(copy)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "trained: iql seed 1" in proc.stdout and "reused: mappo seed 1" in proc.stdout
    assert not (copy / "runs" / "seed_1" / "iql" / "METS-v1_2").exists()
    assert "Resuming" not in (copy / "runs" / "seed_1" / "iql.log").read_text()
    with open(
        copy / "eval" / "iql_seed1_default_2episodes_from1000.json"
    ) as f:  # the new model was evaluated, not the cached one
        assert json.load(f)["model_sha256"] == hashlib.sha256((run / "METS-v1.zip").read_bytes()).hexdigest()
    assert (copy / "tables" / "training_time.md").is_file()


@pytest.mark.slow
def test_no_train_makes_the_tables_of_the_finished_trainings_only(protocol, tmp_path):
    out, _ = protocol
    copy = tmp_path / "copy"
    shutil.copytree(out, copy, symlinks=True)
    os.remove(copy / "runs" / "seed_1" / "iql" / "METS-v1_1" / "done.json")  # as if still training elsewhere
    os.remove(copy / "tables" / "table2.csv")
    proc = _paper(copy, "--no-train")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "not finished (at this budget), left out: iql seed 1" in proc.stdout and "trained:" not in proc.stdout
    assert not (copy / "runs" / "seed_1" / "iql" / "done.json").exists()  # nothing was trained or resumed
    assert json.loads((copy / "protocol_runs.json").read_text()) == json.loads((out / "protocol_runs.json").read_text())
    with open(copy / "tables" / "table2.csv") as f:
        assert [r["algorithms"] for r in csv.DictReader(f)] == ["MAPPO", "lawnmower (planner)"]


@pytest.mark.slow
def test_other_learners_trained_into_the_folder_are_extra_rows_of_tables_2_to_4(protocol, tmp_path):
    """``--algos ippo`` into the protocol's folder, then the protocol without ``--algos``: IPPO is an extra row of
    Table 2 (over seeds and seed by seed too) and of the generalization Tables 3 and 4, not of the figures, the
    ablation Tables 5-6 or the protocol's wall time."""
    out, _ = protocol
    copy = tmp_path / "copy"
    shutil.copytree(out, copy, symlinks=True)
    proc = _paper(copy, "--algos", "ippo")
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    default_rows = [a for a in ARGS if a not in ("mappo", "iql", "--algos")]  # the paper's learners, none trained
    cmd = [sys.executable, "-m", "sb3_mets.experiments", "paper", *default_rows, "--out", str(copy), "--no-train"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "extra rows of Tables 2–4, trained into" in proc.stdout and proc.stdout.rstrip().endswith("report.md")
    for name in ("table2", "table2_seeds", "table2_per_seed"):
        with open(copy / "tables" / f"{name}.csv") as f:
            rows = [r["algorithms"] for r in csv.DictReader(f)]
        assert rows[:3] == ["IQL", "MAPPO", "IPPO"], (name, rows)
    for name in ("table3", "table4", "table3_seeds"):
        with open(copy / "tables" / f"{name}.csv") as f:
            assert "IPPO" in {r["algorithms"] for r in csv.DictReader(f)}, name
    with open(copy / "tables" / "table6.csv") as f:
        assert "IPPO" not in {r["algorithms"] for r in csv.DictReader(f)}
    # each of MAPPO, IQL, IPPO and the planner on the default scenario and 7 generalization ones
    assert "evaluating: 32 evaluations" in proc.stdout
    with open(copy / "tables" / "training_time.csv") as f:
        times = {r["algorithms"]: r for r in csv.DictReader(f)}
    runs = json.loads((copy / "protocol_runs.json").read_text())
    assert "IPPO" not in times and runs[-1]["algos"] == ["ippo"]
    protocol_runs = [r for r in runs if r["algos"] != ["ippo"]]
    assert float(times["the protocol's wall time"]["minutes"]) == pytest.approx(
        sum(r["seconds"] for r in protocol_runs) / 60, rel=1e-3
    )  # the module's runs, one after the other
    assert json.loads((copy / "protocol.json").read_text())["algos"] == ["mappo", "iql", "ippo"]


@pytest.mark.slow
@pytest.mark.xdist_group("test_experiments_stop")  # needs no fixture: free to run beside the module's others
def test_a_stopped_protocol_resumes_its_trainings(tmp_path):
    """SIGTERM to the protocol: the training under way saves its model, the command exits 130; run again, the
    training is resumed from its timestep count (not restarted) and finished."""
    import signal
    import time
    import zipfile

    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "sb3_mets.experiments", "paper", "--budget", "60000", "--seeds", "1", "--algos", "mappo"]
    cmd += ["--planners", "--episodes", "1", "--eval-freq", "60000", "--eval-episodes", "1", "--latency-calls", "2"]
    cmd += ["-params", "n_envs:2", "n_steps:50", "--out", str(out)]
    run = out / "runs" / "seed_1" / "mappo" / "METS-v1_1"
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    progress = run / "progress.csv"  # its first row: the training has taken steps (on a busy machine, seconds after)
    while not (progress.is_file() and len(progress.read_text().splitlines()) > 1):
        if time.time() > deadline or proc.poll() is not None:
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err[-2000:]
    assert "run it again to go on" in err and not (run / "done.json").exists()
    with zipfile.ZipFile(run / "METS-v1.zip") as z:
        saved = json.loads(z.read("data"))["num_timesteps"]
    assert 0 < saved < 60000
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr[-2000:]
    assert "Resuming" in (out / "runs" / "seed_1" / "mappo.log").read_text()
    with zipfile.ZipFile(run / "METS-v1.zip") as z:
        assert json.loads(z.read("data"))["num_timesteps"] >= 60000
    attempts = json.loads((run / "attempts.json").read_text())
    assert [a["exit"] for a in attempts] == [130, 0] and [a["resumed"] for a in attempts] == [False, True]
    done = json.loads((run / "done.json").read_text())
    assert done["seconds"] == pytest.approx(sum(a["seconds"] for a in attempts))


def test_bad_arguments(run_cli):
    code, _, err = run_cli("sb3_mets.experiments.__main__", "paper", "--algos", "dqn", "--out", ".")
    assert code == 2 and "unknown algorithm(s) ['dqn']" in err and "Traceback" not in err


@pytest.mark.xdist_group("test_experiments_stop")
def test_an_off_policy_training_keeps_its_replay_only_while_unfinished(tmp_path):
    """The protocol asks an off-policy learner to save its replay when stopped (so that a resumed training
    samples what it had), and deletes it once the training is done (the protocol keeps the model)."""
    from sb3_mets.experiments.jobs import TrainJob

    params = ("n_envs:2", "learning_starts:60", "buffer_size:500")
    job = TrainJob("iql", 1, 300, str(tmp_path), eval_freq=300, eval_episodes=1, params=params)
    assert "--save-replay-buffer" in job.command()
    assert "--save-replay-buffer" not in TrainJob("mappo", 1, 300, str(tmp_path), eval_freq=300).command()
    assert job.run()["reused"] is False and job.is_done()
    assert not os.path.exists(job.replay_path) and os.path.isfile(job.model_path)
    done = json.loads(open(os.path.join(job.run_dir, "done.json")).read())
    assert "--save-replay-buffer" in done["command"]


def test_the_protocols_wall_time_counts_runs_at_the_same_time_once():
    from sb3_mets.experiments.paper import _wall_seconds

    runs = [
        {"started": "2026-12-17T10:00:00Z", "seconds": 600.0},  # 10:00-10:10
        {"started": "2026-12-17T10:05:00Z", "seconds": 600.0},  # 10:05-10:15, beside the first
        {"started": "2026-12-17T11:00:00Z", "seconds": 60.0},  # later, alone
        {"started": "2026-12-17T10:01:00Z", "seconds": 60.0},  # within the first
    ]
    assert _wall_seconds(runs) == pytest.approx(15 * 60 + 60)
    assert _wall_seconds(runs[2:3]) == 60 and _wall_seconds([]) == 0


def test_the_settings_record_adds_the_algorithms_and_seeds_of_later_runs(tmp_path):
    """Runs that train other rows into the same folder (``--algos iql``, then ``--algos qmix --seeds 2``) leave
    one record of them all; a run with another budget starts it afresh."""
    from sb3_mets.experiments.paper import _record_settings

    def record(budget, seeds, algos):
        _record_settings(str(tmp_path), budget, seeds, algos, ["lawnmower"], 20, 1000, [])
        return json.loads((tmp_path / "protocol.json").read_text())

    record(600, [1, 3], ["mappo", "iql"])
    merged = record(600, [2], ["qmix", "iql"])
    assert merged["algos"] == ["mappo", "iql", "qmix"] and merged["seeds"] == [1, 2, 3] and merged["budget"] == 600
    assert record(900, [2], ["qmix"]) | {"planners": None} == {
        "budget": 900,
        "seeds": [2],
        "algos": ["qmix"],
        "planners": None,
        "episodes": 20,
        "eval_seed": 1000,
        "params": [],
    }
