"""A training a user can leave and come back to: every run resumes with the command it prints, whatever flags
started it; the README's main job itself, stopped twice with Ctrl-C; the default torch threads and progress bar."""

from __future__ import annotations

import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sb3_mets.runs.folders.resume import resume_command
from sb3_mets.train import main

ROOT = Path(__file__).resolve().parent.parent
#: one rollout is 50 steps x 2 env copies x 3 UAVs = 300 agent-steps
TINY = ["-params", "n_envs:2", "n_steps:50", "batch_size:300", "n_epochs:1"]
TINY_CONF = """default:
  n_timesteps: 600
  policy: MAPPOPolicy
  n_envs: 2
  n_steps: 50
  batch_size: 300
  n_epochs: 1
  env_kwargs:
    gcla: false
"""


def _model_data(path):
    from stable_baselines3.common.save_util import load_from_zip_file

    data, _, _ = load_from_zip_file(path, device="cpu")
    return data


def _trial_study(tmp_path) -> list[str]:
    """A journal study with one finished mappo trial (number 0), and the flags that retrain it."""
    import optuna
    from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

    storage = str(tmp_path / "study.log")
    backend = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(storage))
    study = optuna.create_study(storage=backend, study_name="s", direction="maximize")
    params = {"learning_rate": 3e-4, "n_steps": 50, "n_epochs": 2, "chunk_length": 5}
    distributions = {
        "learning_rate": FloatDistribution(1e-4, 2e-3, log=True),
        "n_steps": CategoricalDistribution([50, 100]),
        "n_epochs": IntDistribution(2, 15),
        "chunk_length": CategoricalDistribution([5, 10]),
    }
    study.add_trial(optuna.trial.create_trial(params=params, distributions=distributions, value=1.0))
    return ["--storage", storage, "--study-name", "s", "--trial-id", "0"]


#: (flags that start the run, what the resumed run must still have: attribute -> value)
CASES = {
    "-n": (["-n", "600", *TINY], {"n_epochs": 1}),
    "-conf without -n": (["-conf", "tiny.yml"], {"n_epochs": 1}),
    "-params": (["-n", "600", *TINY[:-1], "n_epochs:3"], {"n_epochs": 3}),
    "--env-kwargs": (["-n", "600", *TINY, "--env-kwargs", "max_steps:30"], {"max_steps": 30}),
    "-optimize trial": (["-n", "600", "-params", "n_envs:2", "batch_size:300"], {"n_epochs": 2, "chunk_length": 5}),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES)
def test_any_run_resumes_with_the_command_it_prints(case, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "tiny.yml").write_text(TINY_CONF)
    flags, kept = CASES[case]
    if case == "-optimize trial":
        flags = [*flags, *_trial_study(tmp_path)]
    run = os.path.join("logs", "mappo", "METS-v1_1")
    assert main(["--algo", "mappo", "-f", "logs", "--seed", "2", "--eval-freq", "-1", *flags]) == 0
    assert _model_data(os.path.join(run, "METS-v1.zip"))["num_timesteps"] == 600
    command = shlex.split(resume_command(run))
    assert command[0] == os.path.relpath(sys.executable) or command[0] == sys.executable
    # the printed command, with -n to go further: it goes on from 600 to the new budget, in the same folder
    assert main([*command[3:], "-n", "1200"]) == 0
    model = os.path.join(run, "METS-v1.zip")
    data = _model_data(model)
    assert data["num_timesteps"] == 1200 and os.listdir(os.path.join("logs", "mappo")) == ["METS-v1_1"]
    for key, value in kept.items():
        assert (data["env_config"][key] if key == "max_steps" else data[key]) == value, key
    capsys.readouterr()
    # and without -n: the budget it was started with (the config's, for a run started without -n)
    assert main(command[3:]) == 0
    if case == "-conf without -n":
        assert "already has 1200 of 600 timesteps: nothing to do" in capsys.readouterr().out


def test_an_evaluation_cut_short_by_the_interruption_is_made_when_the_run_resumes(tmp_path, monkeypatch):
    """A stop during an evaluation saves the model with that block's timesteps but no evaluation of it: the
    resumed run evaluates that block first, so that every block of ``--eval-freq`` is evaluated once."""
    import numpy as np

    monkeypatch.chdir(tmp_path)
    run = os.path.join("logs", "mappo", "METS-v1_1")
    flags = ["--algo", "mappo", "-f", "logs", "--seed", "2", "--eval-freq", "600", "--eval-episodes", "1", *TINY]
    assert main([*flags, "-n", "1200"]) == 0
    path = os.path.join(run, "evaluations.npz")
    with np.load(path) as data:
        assert data["timesteps"].tolist() == [600, 1200]
        kept = {k: data[k][:1] for k in data.files}  # as if the stop had come during the evaluation at 1200
    np.savez(path, **kept)
    assert main(["--resume", run, "-n", "1800"]) == 0
    with np.load(path) as data:
        assert data["timesteps"].tolist() == [600, 1200, 1800]


@pytest.mark.slow
def test_the_readme_main_job_resumes_with_the_command_it_prints(tmp_path):
    """``bash scripts/bootstrap.sh train`` (the README's main job, without -n), stopped with Ctrl-C; the command it
    prints, run from the repository root, goes on from where it stopped and stops again with Ctrl-C."""
    if sys.prefix == sys.base_prefix:
        pytest.skip("the tests are not run from a virtualenv: bootstrap.sh would install into this Python")
    env = {**os.environ, "SB3_METS_VENV": sys.prefix}
    flags = ["-f", str(tmp_path / "logs"), "--eval-freq", "-1", "--seed", "1"]
    run = tmp_path / "logs" / "ets_mappo" / "METS-v1_1"

    def stop_when_it_logs(proc, after: int) -> tuple[int, str]:
        deadline = time.time() + 600
        progress = run / "progress.csv"
        while time.time() < deadline and proc.poll() is None:
            if progress.is_file() and len(progress.read_text().splitlines()) > after:
                break
            time.sleep(0.5)
        assert proc.poll() is None, proc.stderr.read()[-3000:]
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=300)
        return proc.returncode, err

    def start(command: list[str]) -> subprocess.Popen:
        return subprocess.Popen(
            command,
            cwd=ROOT,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # Ctrl-C's default, as in a terminal
        )

    rc, err = stop_when_it_logs(start(["bash", "scripts/bootstrap.sh", "train", *flags]), after=1)
    assert rc == 130 and "Traceback" not in err, err[-3000:]
    printed = err.split("Resume it with:\n")[1].splitlines()[0].strip()
    assert printed.endswith(f"-m sb3_mets.train --resume {run}") and "python" in printed.split()[0]
    first = _model_data(run / "METS-v1.zip")["num_timesteps"]
    rows = len((run / "progress.csv").read_text().splitlines())
    rc, err = stop_when_it_logs(start(shlex.split(printed)), after=rows)
    assert rc == 130 and "Traceback" not in err, err[-3000:]
    assert _model_data(run / "METS-v1.zip")["num_timesteps"] > first


def test_the_default_torch_threads_and_the_progress_bar(tmp_path, monkeypatch):
    """One torch thread unless asked (train, experiments' workers, benchmarks); the progress bar is on in a
    terminal, off when stdout is a file, and -P forces it."""
    import torch
    from stable_baselines3.common.callbacks import ProgressBarCallback

    from sb3_mets.cli import TORCH_THREADS, set_torch_threads
    from sb3_mets.experiments.jobs import TrainJob
    from sb3_mets.train import build_parser

    assert TORCH_THREADS == 1 and build_parser().parse_args([]).num_threads == TORCH_THREADS
    assert TrainJob("mappo", 1, 300, str(tmp_path), 300).threads == TORCH_THREADS
    threads = torch.get_num_threads()
    try:
        assert set_torch_threads(1) == 1
    finally:
        torch.set_num_threads(threads)

    import sb3_mets.exp_manager as em

    seen = []
    original = em.METSExperimentManager.create_callbacks

    def spy(self):
        original(self)
        seen.append(any(isinstance(c, ProgressBarCallback) for c in self.callbacks))

    monkeypatch.setattr(em.METSExperimentManager, "create_callbacks", spy)
    monkeypatch.chdir(tmp_path)
    base = ["--algo", "mappo", "-n", "300", "--eval-freq", "-1", "-f", "logs", *TINY]
    for tty, flags in ((False, []), (False, ["-P"]), (True, [])):
        monkeypatch.setattr(sys.stdout, "isatty", lambda tty=tty: tty)
        assert main([*base, *flags]) == 0
    assert seen == [False, True, True]
