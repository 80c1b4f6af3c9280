"""The resident memory of a fresh process running a METS VecEnv, the env benchmark's probe
(:func:`sb3_mets.benchmarks.env.run_env_benchmarks`)::

    python -m sb3_mets.benchmarks.memory_probe COPIES '{"n_uavs": 3}' sb3|batch

makes the native VecEnv of ``COPIES`` copies (``sb3``: SB3's ``METSVecEnv``, which imports torch; ``batch``: the
``METSBatchEnv`` without SB3), takes 1,000 random steps and prints one JSON line: the resident memory before the
VecEnv was made (``rss_imports_mb``: Python, NumPy and what the env class imports) and after (``rss_mb``). It
imports only the env layer, so that what it measures is the env's.
"""

from __future__ import annotations

import json
import os
import sys

import numpy as np

__all__ = ["rss_mb", "probe"]


def rss_mb() -> float:
    """This process's resident memory in MB (NaN where ``/proc`` does not tell it)."""
    try:
        with open(f"/proc/{os.getpid()}/status") as f:
            return int(f.read().split("VmRSS:")[1].split()[0]) / 1024
    except (OSError, IndexError, ValueError):
        return float("nan")


def probe(copies: int, env_kwargs: dict, kind: str, steps: int = 1000) -> dict[str, float]:
    """The memory before and after ``steps`` random steps of a fresh VecEnv (``kind`` "sb3" or "batch")."""
    import sb3_mets.envs

    cls = getattr(sb3_mets.envs, "METSVecEnv" if kind == "sb3" else "METSBatchEnv")  # imports what it needs
    before = rss_mb()
    venv = cls(copies, seed=0, **env_kwargs)
    venv.reset()
    actions = np.random.default_rng(0).integers(0, venv.action_space.n, (64, venv.num_envs))
    for i in range(steps):
        venv.step(actions[i % 64])
    return {"rss_imports_mb": before, "rss_mb": rss_mb()}


if __name__ == "__main__":
    print(json.dumps(probe(int(sys.argv[1]), json.loads(sys.argv[2]), sys.argv[3])))
