"""The tests' fixtures (hand-set draws and crafted scenarios: handmade.py)."""

from __future__ import annotations

import os

# One torch (OpenMP) thread per test process and per training it starts (they inherit the environment): the
# suite runs two pytest workers on two cores, and a process with as many threads as cores, beside another
# busy one, spends most of its time in threads waiting for each other on tensors this small (docs/PERFORMANCE.md,
# "A busy machine"). Set before torch is imported.
os.environ.setdefault("OMP_NUM_THREADS", "1")

import matplotlib  # noqa: E402
import pytest  # noqa: E402

matplotlib.use("Agg")

from sb3_mets.envs import mets_v1  # noqa: E402


@pytest.fixture
def default_env():
    env = mets_v1.parallel_env()
    env.reset(seed=1)
    return env


@pytest.fixture
def run_cli(capsys, monkeypatch, tmp_path):
    """``run_cli(module, *argv)``: a CLI's ``main(argv)`` in this process, from ``tmp_path`` (the current folder, as a
    user's shell), as (exit status, stdout, stderr); an argparse error's ``SystemExit`` gives its status."""
    import importlib

    monkeypatch.chdir(tmp_path)

    def run(module: str, *argv: str) -> tuple[int, str, str]:
        main = importlib.import_module(module).main
        try:
            code = main(list(argv))
        except SystemExit as exit_:
            code = exit_.code if isinstance(exit_.code, int) else 1
        out, err = capsys.readouterr()
        return code, out, err

    return run
