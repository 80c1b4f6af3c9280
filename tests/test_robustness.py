"""Nothing lost: interrupted and resumed training, atomic writes, unwritable folders and full disks."""

from __future__ import annotations

import csv
import errno
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from sb3_mets.common.records.io import append_json, atomic_open, read_json_list, write_json

TINY_MAPPO = ["-params", "n_envs:2", "n_steps:50", "batch_size:300", "n_epochs:1"]
TINY_QMIX = ["-params", "n_envs:2", "learning_starts:300", "buffer_size:2000", "batch_size:32"]


def _default_sigint():
    # A command started in the background by a non-interactive shell (`nohup pytest ... &`) inherits SIGINT
    # ignored, and so would the training started here (an ignored signal stays ignored across exec): give it
    # Ctrl-C's default, as in a terminal, whatever the test runner was started with.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _train(*args, cwd, **kw):
    return subprocess.Popen(
        [sys.executable, "-m", "sb3_mets.train", *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
        **kw,
    )


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def _interrupt_when_running(proc, run, sig, rows=8, timeout=240):
    """Send ``sig`` once the run has logged ``rows`` progress rows; returns (rc, stdout, stderr)."""
    t0 = time.time()
    progress = run / "progress.csv"
    while time.time() - t0 < timeout:
        if progress.is_file() and len(progress.read_text().splitlines()) > rows:
            break
        if proc.poll() is not None:
            pytest.fail("training ended before it could be interrupted:\n" + proc.stderr.read()[-2000:])
        time.sleep(0.2)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=300)
    return proc.returncode, out, err


def _num_timesteps(path):
    from stable_baselines3.common.save_util import load_from_zip_file

    data, _, _ = load_from_zip_file(path, device="cpu")
    return data["num_timesteps"]


@pytest.mark.slow
@pytest.mark.parametrize(
    "algo, sig, extra",
    [("mappo", signal.SIGINT, TINY_MAPPO), ("qmix", signal.SIGTERM, [*TINY_QMIX, "--save-replay-buffer"])],
)
def test_interrupt_saves_and_resume_continues(algo, sig, extra, tmp_path):
    n = 30_000
    args = ["--algo", algo, "-n", str(n), "--seed", "5", "-f", "logs", "--eval-freq", "1200", "--eval-episodes", "1"]
    run = tmp_path / "logs" / algo / "METS-v1_1"
    rc, out, err = _interrupt_when_running(_train(*args, *extra, cwd=tmp_path), run, sig)
    assert rc == 130, f"stdout: {out[-1500:]}\nstderr: {err[-2000:]}"
    assert f"python -m sb3_mets.train --resume logs/{algo}/METS-v1_1" in err and "Traceback" not in err
    done = _num_timesteps(run / "METS-v1.zip")
    assert 0 < done < n
    if algo == "qmix":
        assert (run / "replay_buffer.pkl").is_file()
    before = _rows(run / "progress.csv")
    evals_before = np.load(run / "evaluations.npz")["timesteps"].tolist()
    monitor_before = len((run / "monitor.csv").read_text().splitlines())

    proc = _train("--resume", f"logs/{algo}/METS-v1_1", cwd=tmp_path)
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err[-3000:]
    assert sorted(os.listdir(tmp_path / "logs" / algo)) == ["METS-v1_1"]  # the same folder, no new run
    final = _num_timesteps(run / "METS-v1.zip")  # the budget of the first command, counted on (an on-policy
    assert n <= final < n + 300  # learner that was stopped mid-rollout ends with its last whole rollout)
    if algo == "qmix":
        assert "Loading replay buffer" in out
    after = _rows(run / "progress.csv")
    steps = [int(r["time/total_timesteps"]) for r in after]
    assert after[: len(before)] == before and max(steps) >= n - 2 * 300
    # the first new row comes after the stop, or is the evaluation of the block that the stop cut short (a stop
    # during the evaluation at a block's end: the resumed run evaluates it first, at the stopped count)
    cut_short = done % 1200 == 0 and done not in evals_before
    assert steps[len(before)] > done or (cut_short and steps[len(before)] == done and after[len(before)]["eval/mean_reward"])
    evals = np.load(run / "evaluations.npz")["timesteps"].tolist()
    assert evals[: len(evals_before)] == evals_before and evals[-1] > done
    assert evals == list(range(1200, final + 1, 1200))  # the first command's schedule, every block once
    assert len((run / "monitor.csv").read_text().splitlines()) > monitor_before


def test_a_stop_during_the_evaluation_at_a_block_end_is_evaluated_on_resume(run_cli, tmp_path, monkeypatch):
    """A stop (SIGTERM: a test runner started in the background may ignore Ctrl-C's SIGINT, and so would the
    training) while the evaluation at 1,200 agent-steps runs: the model is saved at 1,200 without that evaluation;
    the resumed run evaluates that block first (a progress row at 1,200), then trains on, every block once."""
    from sb3_mets.runs.evaluation import flights

    evaluate_team, stopped = flights.evaluate_team, []

    def stop_at_the_first_evaluation(model, *args, **kwargs):
        if not stopped:
            stopped.append(model.num_timesteps)
            os.kill(os.getpid(), signal.SIGTERM)  # the training's handler raises KeyboardInterrupt here
        return evaluate_team(model, *args, **kwargs)

    monkeypatch.setattr(flights, "evaluate_team", stop_at_the_first_evaluation)
    args = ["--algo", "mappo", "-n", "3600", "--seed", "5", "-f", "logs", "--eval-freq", "1200", "--eval-episodes", "1"]
    code, _, err = run_cli("sb3_mets.train", *args, *TINY_MAPPO)
    assert code == 130 and "--resume logs/mappo/METS-v1_1" in err
    run = tmp_path / "logs" / "mappo" / "METS-v1_1"
    assert stopped == [1200] and _num_timesteps(run / "METS-v1.zip") == 1200
    assert not (run / "evaluations.npz").exists()
    before = _rows(run / "progress.csv")
    assert [int(r["time/total_timesteps"]) for r in before] == [300, 600, 900]  # the rollouts trained before the stop

    code, _, err = run_cli("sb3_mets.train", "--resume", "logs/mappo/METS-v1_1")
    assert code == 0, err[-2000:]
    after = _rows(run / "progress.csv")  # its header gained the evaluation's columns
    assert [{k: r[k] for k in old} for r, old in zip(after, before)] == before
    new = after[3:]
    assert int(new[0]["time/total_timesteps"]) == 1200 and new[0]["eval/mean_reward"] and not new[0]["train/value_loss"]
    assert all(int(r["time/total_timesteps"]) > 1200 for r in new[1:])
    assert np.load(run / "evaluations.npz")["timesteps"].tolist() == [1200, 2400, 3600]
    assert _num_timesteps(run / "METS-v1.zip") == 3600


def test_resume_of_a_folder_that_is_not_a_run(run_cli):
    code, _, err = run_cli("sb3_mets.train", "--resume", "nowhere")
    assert code == 2 and "--resume 'nowhere': no args.yml" in err and "Traceback" not in err


def test_atomic_writes_keep_the_previous_file(tmp_path):
    path = tmp_path / "results.json"
    write_json(path, {"ok": 1})
    with pytest.raises(RuntimeError), atomic_open(path, "w") as f:
        f.write('{"half": ')
        raise RuntimeError("crash mid-write")
    assert path.read_text().strip().startswith('{\n  "ok": 1') and os.listdir(tmp_path) == ["results.json"]


def test_append_json_extends_the_list_on_disk(tmp_path):
    path = tmp_path / "runs.json"
    assert read_json_list(path) == []
    assert append_json(path, {"a": 1}) == [{"a": 1}]
    assert append_json(path, {"a": 2}) == [{"a": 1}, {"a": 2}]
    assert read_json_list(path) == [{"a": 1}, {"a": 2}]
    assert append_json(path, {"a": 3}, fresh=True) == [{"a": 3}]  # a new list over the old one
    assert read_json_list(path) == [{"a": 3}]


def test_atomic_writes_keep_the_umasks_mode(tmp_path):
    old = os.umask(0o022)
    try:
        write_json(tmp_path / "a.json", {"ok": 1})
        assert (os.stat(tmp_path / "a.json").st_mode & 0o777) == 0o644  # readable by the team, as open() gives
        os.umask(0o077)
        write_json(tmp_path / "b.json", {"ok": 1})
        assert (os.stat(tmp_path / "b.json").st_mode & 0o777) == 0o600
        os.chmod(tmp_path / "a.json", 0o664)
        write_json(tmp_path / "a.json", {"ok": 2})  # a file written again keeps its own mode
        assert (os.stat(tmp_path / "a.json").st_mode & 0o777) == 0o664
    finally:
        os.umask(old)


def test_a_crash_while_saving_a_model_keeps_the_old_one(tmp_path, monkeypatch):
    import torch as th

    from sb3_mets.envs import build_vec_env
    from sb3_mets.iql import IQL

    model = IQL(env=build_vec_env(1, seed=0, max_steps=5), buffer_size=50, learning_starts=10, seed=0)
    model.save(tmp_path / "m")
    good = (tmp_path / "m.zip").read_bytes()
    real_save = th.save

    def failing_save(obj, f, *a, **k):
        real_save(obj, f, *a, **k)
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(th, "save", failing_save)
    with pytest.raises(OSError):
        model.save(tmp_path / "m")
    monkeypatch.setattr(th, "save", real_save)
    assert (tmp_path / "m.zip").read_bytes() == good and sorted(os.listdir(tmp_path)) == ["m.zip"]
    IQL.load(tmp_path / "m.zip")  # still a readable model


def test_an_unwritable_log_folder_stops_before_training(run_cli, tmp_path):
    (tmp_path / "a_file").write_text("x")
    code, _, err = run_cli("sb3_mets.train", "--algo", "mappo", "-n", "600", "-f", "a_file/logs", *TINY_MAPPO)
    assert code == 2 and "cannot write to the log folder 'a_file/logs'" in err and "Traceback" not in err


def test_a_full_disk_is_a_clear_error(tmp_path, monkeypatch):
    from sb3_mets import train
    from sb3_mets.common.learners.mets_model import METSModelMixin

    def full(self, path, exclude=None, include=None):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(METSModelMixin, "save", full)
    rc = train.main(["--algo", "mappo", "-n", "200", "-f", "logs", "--eval-freq", "-1", *TINY_MAPPO])
    assert rc == 2
    assert (tmp_path / "logs" / "mappo" / "METS-v1_1" / "progress.csv").is_file()  # what was written is kept
