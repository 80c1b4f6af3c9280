"""The experiment grid on a local Ray (2 CPUs): a tiny 2 × 2 grid end to end, with a training killed mid-run."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

pytest.importorskip("ray", reason="ray is not installed (the tests extra installs it: pip install 'sb3_mets[ray]')")

TABLES = ["table2", "table2_seeds", "table3", "table3_seeds", "table4", "table4_seeds", "table5", "table6", "table6_seeds"]


def _trainings_of(out: str) -> list[int]:
    """PIDs of the training subprocesses writing into ``out``."""
    pids = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                cmd = f.read().decode(errors="replace").split("\0")
        except OSError:
            continue
        if "sb3_mets.train" in cmd and any(out in c for c in cmd):
            pids.append(int(entry))
    return pids


@pytest.mark.slow
@pytest.mark.skipif(not os.path.isdir("/proc"), reason="finds the training processes through /proc")
def test_tiny_grid_on_local_ray_survives_a_killed_training(tmp_path):
    out = str(tmp_path / "grid")
    cmd = [sys.executable, "-m", "sb3_mets.experiments", "paper", "--budget", "600", "--seeds", "1", "2"]
    cmd += ["--algos", "mappo", "iql", "--episodes", "2", "--eval-freq", "300", "--eval-episodes", "1"]
    cmd += ["--latency-calls", "5", "--planners", "lawnmower", "-params", "n_envs:2", "--out", out]
    cmd += ["--ray-address", "local", "--retries", "2"]
    env = {**os.environ, "RAY_ADDRESS": "", "RAY_AUTH_MODE": "disabled"}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    killed, t0 = None, time.time()
    while killed is None and time.time() - t0 < 600 and proc.poll() is None:
        pids = _trainings_of(out)
        if pids:
            time.sleep(1.0)  # let it get going
            os.kill(pids[0], signal.SIGKILL)
            killed = pids[0]
        time.sleep(0.2)
    stdout, stderr = proc.communicate(timeout=1500)
    assert killed is not None, "no training subprocess was seen"
    assert proc.returncode == 0, stdout[-2000:] + stderr[-3000:]
    assert "FAILED" not in stdout
    for seed in (1, 2):
        for algo in ("mappo", "iql"):
            assert os.path.isfile(os.path.join(out, "runs", f"seed_{seed}", algo, "METS-v1_1", "done.json"))
    for name in TABLES:
        assert os.path.isfile(os.path.join(out, "tables", f"{name}.md")), name
    figures = sorted(os.listdir(os.path.join(out, "figures")))  # Figs. 8-12 and rliable's performance profile
    assert len(figures) == 6 and "performance_profile.png" in figures, figures
