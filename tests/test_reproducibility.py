"""The same seed and config give the same training curve and evaluation; a run folder is enough to repeat it."""

from __future__ import annotations

import csv
import subprocess
import sys

import numpy as np
import pytest

TINY = {
    "mappo": ["n_envs:2", "n_steps:50", "batch_size:300", "n_epochs:2"],
    "ets_mappo": ["n_envs:2", "n_steps:50", "batch_size:300", "n_epochs:1"],
    "qmix": ["n_envs:2", "learning_starts:300", "buffer_size:1000", "batch_size:32"],
}
TIMING = ("time/fps", "time/time_elapsed")


def _train(cwd, folder, algo, *extra):
    args = ["--algo", algo, "-n", "1800", "--seed", "9", "-f", folder, "--eval-freq", "900", "--eval-episodes", "2"]
    proc = subprocess.run(
        [sys.executable, "-m", "sb3_mets.train", *args, *extra], cwd=cwd, capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return cwd / folder / algo / "METS-v1_1"


def _curve(run):
    with open(run / "progress.csv") as f:
        return [{k: v for k, v in row.items() if k not in TIMING} for row in csv.DictReader(f)]


def _evaluations(run):
    with np.load(run / "evaluations.npz") as data:
        return {k: data[k].tolist() for k in data.files}


@pytest.mark.slow
@pytest.mark.parametrize("algo", sorted(TINY))
def test_same_seed_same_curve_and_a_run_folder_repeats_it(algo, tmp_path):
    a = _train(tmp_path, "a", algo, "-params", *TINY[algo])
    b = _train(tmp_path, "b", algo, "-params", *TINY[algo])
    curve = _curve(a)
    assert len(curve) >= 3 and curve == _curve(b)
    assert _evaluations(a) == _evaluations(b)
    # the run's own config.yml (rl_zoo3's saved hyperparameters) as -conf, and its args: the same run again
    c = _train(tmp_path, "c", algo, "-conf", str(a / "METS-v1" / "config.yml"))
    assert _curve(c) == curve and _evaluations(c) == _evaluations(a)
