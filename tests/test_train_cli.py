"""The training and enjoy CLIs end to end, in a temp folder, with a tiny budget."""

from __future__ import annotations

import csv
import hashlib
import json
import os
import subprocess
import sys
import zipfile

import numpy as np
import pytest

#: one pytest-xdist worker runs this module (with --dist loadgroup), so its module fixture is built once
pytestmark = pytest.mark.xdist_group("test_train_cli")

TINY = [
    "-n",
    "1200",
    "--eval-freq",
    "600",
    "--eval-episodes",
    "2",
    "--seed",
    "3",
    "-params",
    "n_envs:2",
    "n_steps:50",
    "batch_size:300",
    "n_epochs:1",
]


def _run(module, *args, cwd):
    return subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True, cwd=cwd, timeout=600)


def _digest(folder):
    out = {}
    for root, _, files in os.walk(folder):
        for f in files:
            path = os.path.join(root, f)
            with open(path, "rb") as fh:
                out[os.path.relpath(path, folder)] = hashlib.sha256(fh.read()).hexdigest()
    return out


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    cwd = tmp_path_factory.mktemp("cli")
    proc = _run("sb3_mets.train", "--algo", "ets_mappo", "--env", "METS-v1", "-f", "logs", "--final-eval", "2", *TINY, cwd=cwd)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return cwd, proc


@pytest.mark.slow
def test_train_writes_the_rl_zoo_layout(trained):
    cwd, proc = trained
    run = cwd / "logs" / "ets_mappo" / "METS-v1_1"
    for name in (
        "METS-v1.zip",
        "best_model.zip",
        "evaluations.npz",
        "monitor.csv",
        "progress.csv",
        "METS-v1/config.yml",
        "METS-v1/args.yml",
    ):
        assert (run / name).is_file(), name
    ev = np.load(run / "evaluations.npz")
    assert ev["timesteps"].tolist() == [600, 1200]
    assert ev["results"].shape == (2, 2) and ev["coverage_rate"].shape == (2, 2)
    assert (ev["coverage_rate"] > 0).all()
    with open(run / "progress.csv") as f:
        rows = list(csv.DictReader(f))
    assert {
        "rollout/ep_coverage_rate_mean",
        "eval/coverage_rate",
        "eval/first_searches",
        "time/env_steps",
        "train/value_loss",
    } <= set(rows[0])
    config = (run / "METS-v1" / "config.yml").read_text()
    assert "gcla: true" in config and "obs_type: dict" in config
    assert "coverage_rate" in proc.stdout  # metrics on stdout
    assert "final evaluation of logs/ets_mappo/METS-v1_1/METS-v1.zip: 2 episodes" in proc.stdout
    with open(run / "monitor.csv") as f:
        assert "coverage_rate" in f.read()


@pytest.mark.slow
def test_continue_training_and_enjoy(trained):
    cwd, _ = trained
    first = cwd / "logs" / "ets_mappo" / "METS-v1_1" / "METS-v1.zip"
    proc = _run("sb3_mets.train", "--algo", "ets_mappo", "-i", str(first), "-f", "logs", *TINY, cwd=cwd)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Loading pretrained agent" in proc.stdout
    assert (cwd / "logs" / "ets_mappo" / "METS-v1_2" / "METS-v1.zip").is_file()
    proc = _run(
        "sb3_mets.enjoy",
        "--algo",
        "ets_mappo",
        "-f",
        "logs",
        "--exp-id",
        "1",
        "--episodes",
        "2",
        "--gif",
        "flight.gif",
        cwd=cwd,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "coverage_rate" in proc.stdout and "mean ± std" in proc.stdout
    assert (cwd / "flight.gif").stat().st_size > 10_000
    from PIL import Image

    with Image.open(cwd / "flight.gif") as gif:
        assert gif.n_frames == 51  # the reset picture and 50 steps


@pytest.mark.slow
@pytest.mark.parametrize(
    "args, message",
    [
        (["--algo", "ppo2"], "--algo 'ppo2' is unknown"),
        (["--algo", "mappo", "--env", "CartPole-v1"], "--env 'CartPole-v1' is unknown"),
        (["--algo", "mappo", "--env-kwargs", "grid_sise:[5,5]"], "Unknown METS config key"),
        (["--algo", "mappo", "--env-kwargs", "sensor_p:3.0"], "sensor_p=3.0 is invalid"),
        (["--algo", "mappo", "--env-kwargs", "gcla:True"], "runs with gcla=False"),
        (["--algo", "mappo", "-conf", "bad.yml"], "is not valid YAML"),
        (["--algo", "mappo", "-conf", "missing.yml"], "No hyperparameter file"),
        (["--algo", "mappo", "-i", "nope.zip"], "no such model file"),
        (["--algo", "mappo", "--vec-env", "subproc"], "--vec-env 'subproc' is invalid"),
        (["--algo", "mappo", "-conf", "badkey.yml"], "'n_epoch': not a hyperparameter of mappo"),
        (["--algo", "mappo", "-i", "broken.zip"], "-i broken.zip is not a saved model (no zip file)"),
        (
            ["--algo", "ets_mappo", "-i", "logs/ets_mappo/METS-v1_1/METS-v1.zip", "--env-kwargs", "grid_size:[12,12]"],
            "grid_size 20×20 in the model vs 12×12 asked",
        ),
        (["--algo", "mappo", "-f", "bad.yml/logs"], "cannot write to the log folder"),
        (["--resume", "logs/nowhere"], "no args.yml"),
        (["--algo", "mappo", "-n", "-5"], "'-5' is invalid; allowed: a positive integer of agent-steps"),
        (["--algo", "mappo", "--env-kwargs", "max_steps=80"], "allowed: key:value, e.g. max_steps:100"),
        (["--algo", "mappo", "-params", "env_kwargs:5"], "-params env_kwargs must be a mapping"),
        (["--algo", "mappo", "-params", "env_kwargs:dict(max_steps=f(2))"], "env_kwargs 'dict(max_steps=f(2))' cannot"),
    ],
)
def test_bad_input_exits_clearly_and_leaves_runs_untouched(trained, args, message):
    cwd, _ = trained
    (cwd / "bad.yml").write_text("default:\n  n_timesteps: [1, 2\n  policy: x\n")
    (cwd / "broken.zip").write_bytes(b"not a zip")
    (cwd / "badkey.yml").write_text("default:\n  n_timesteps: 1000\n  policy: MAPPOPolicy\n  n_epoch: 3\n")
    before = _digest(cwd / "logs")
    proc = _run(
        "sb3_mets.train", "-f", "logs", *TINY, *args, cwd=cwd
    )  # the case's flags last: a repeated flag's last value wins
    assert proc.returncode != 0
    assert message in proc.stderr, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    assert _digest(cwd / "logs") == before


@pytest.mark.slow
def test_params_env_kwargs_update_the_configs_as_env_kwargs_do(tmp_path):
    """``-params env_kwargs:dict(...)`` (what ``experiments paper -params`` passes on) updates the zoo config's
    env_kwargs key by key, under ``--env-kwargs``: the GCLA row keeps its ``gcla: true`` and ``agent_id``."""
    args = ["--algo", "gcla_mappo", "-n", "300", "--eval-freq", "300", "--eval-episodes", "1", "-f", "logs"]
    params = ["n_envs:2", "n_steps:50", "batch_size:150", "n_epochs:1", "env_kwargs:dict(ascent_steps=7, max_steps=25)"]
    proc = _run("sb3_mets.train", *args, "-params", *params, "--env-kwargs", "max_steps:30", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    with zipfile.ZipFile(tmp_path / "logs/gcla_mappo/METS-v1_1/METS-v1.zip") as archive:
        scenario = json.loads(archive.read("data"))["env_config"]  # the env the model was trained on
    assert scenario["ascent_steps"] == 7 and scenario["max_steps"] == 30  # --env-kwargs over -params
    assert scenario["gcla"] is True and scenario["agent_id"] is True  # the zoo config's, kept


def test_enjoy_bad_model_and_planner(run_cli, tmp_path):
    code, _, err = run_cli("sb3_mets.enjoy", "--algo", "mappo", "--model", "missing.zip")
    assert code == 2 and "No model file" in err
    (tmp_path / "broken.zip").write_bytes(b"not a zip")
    code, _, err = run_cli("sb3_mets.enjoy", "--algo", "mappo", "--model", "broken.zip")
    assert code == 2 and "not a readable mappo model" in err and "Traceback" not in err
    code, out, _ = run_cli("sb3_mets.enjoy", "--algo", "greedy_entropy", "--episodes", "1", "--no-render")
    assert code == 0 and "coverage_rate" in out


@pytest.mark.slow
def test_schedules_tensorboard_and_checkpoints(tmp_path):
    (tmp_path / "my.yml").write_text(
        "METS-v1:\n  n_timesteps: 1200\n  policy: MAPPOPolicy\n  n_envs: 2\n  n_steps: 50\n  batch_size: 300\n"
        "  n_epochs: 1\n  learning_rate: lin_5e-4\n  critic_learning_rate: lin_1e-3\n"
        '  policy_kwargs: "dict(net_arch=[32, 32])"\n  env_kwargs:\n    agent_id: true\n    max_steps: 20\n'
    )
    proc = _run(
        "sb3_mets.train",
        "--algo",
        "mappo",
        "-conf",
        "my.yml",
        "-tb",
        "tb",
        "--save-freq",
        "600",
        "--eval-freq",
        "-1",
        "-P",
        "--vec-env",
        "supersuit",
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    run = tmp_path / "logs" / "mappo" / "METS-v1_1"
    assert sorted(p.name for p in run.glob("rl_model_*_steps.zip")) == ["rl_model_1200_steps.zip", "rl_model_600_steps.zip"]
    assert list((tmp_path / "tb").rglob("events.out.tfevents.*"))
    with open(run / "progress.csv") as f:
        rows = list(csv.DictReader(f))
    lrs = [float(r["train/learning_rate"]) for r in rows if r["train/learning_rate"]]
    critic = [float(r["train/critic_learning_rate"]) for r in rows if r["train/critic_learning_rate"]]
    assert lrs[0] < 5e-4 and lrs[-1] < lrs[0] and critic[0] > lrs[0]  # linear schedules, both networks
    from sb3_mets.mappo import MAPPO

    model = MAPPO.load(run / "METS-v1.zip")
    assert model.policy.net_arch == [32, 32] and model.env_config["max_steps"] == 20
    from sb3_mets.runs.folders.files import read_run_yaml

    assert read_run_yaml(str(run / "METS-v1" / "args.yml"))["vec_env"] == "supersuit"


@pytest.mark.slow
def test_an_eval_freq_above_the_budget_evaluates_once_at_the_end(tmp_path):
    args = [a if a != "600" else "100000" for a in TINY]  # --eval-freq 100000 > -n 1200
    proc = _run("sb3_mets.train", "--algo", "mappo", "-f", "logs", *args, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "--eval-freq 100000 is above the budget -n 1200" in proc.stderr
    run = tmp_path / "logs" / "mappo" / "METS-v1_1"
    assert (run / "best_model.zip").exists()
    assert len(np.load(run / "evaluations.npz")["timesteps"]) == 1
