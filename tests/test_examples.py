"""The scripts in examples/ run as a user runs them (a subprocess each, from a fresh folder), with a small budget
(``SB3_METS_EXAMPLE_STEPS``), and import only sb3_mets's public names."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SCRIPTS = sorted(p.name for p in EXAMPLES.glob("*.py"))


def _run(script: str, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "SB3_METS_EXAMPLE_STEPS": "4800"}  # one rollout of the learners' default 8 copies
    return subprocess.run(
        [sys.executable, str(EXAMPLES / script), *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=900
    )


@pytest.mark.parametrize("script", SCRIPTS)
def test_examples_import_only_public_names(script):
    """``from sb3_mets import ...`` (or ``import sb3_mets``): no path inside the package that could move."""
    tree = ast.parse((EXAMPLES / script).read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("sb3_mets"):
            assert node.module == "sb3_mets", f"{script}: from {node.module} import ..."
        if isinstance(node, ast.Import):
            assert all(not a.name.startswith("sb3_mets.") for a in node.names), script


@pytest.mark.slow
def test_every_example_runs(tmp_path):
    assert set(SCRIPTS) == {"fly_saved_model.py", "ppo_shared_policy.py", "random_rollout.py", "train_ets_mappo.py"}
    printed = {}
    for script in ("random_rollout.py", "ppo_shared_policy.py", "train_ets_mappo.py"):
        proc = _run(script, cwd=tmp_path)
        assert proc.returncode == 0, f"{script}:\n{proc.stderr[-3000:]}"
        printed[script] = proc.stdout
    assert (tmp_path / "random_rollout.png").is_file() and (tmp_path / "ets_mappo_metsv1.zip").is_file()
    assert "coverage  PPO" in printed["ppo_shared_policy.py"] and "coverage_rate" in printed["train_ets_mappo.py"]
    proc = _run("fly_saved_model.py", "ets_mappo_metsv1.zip", "flight.gif", cwd=tmp_path)  # the model trained above
    assert proc.returncode == 0 and (tmp_path / "flight.gif").stat().st_size > 0, proc.stderr[-3000:]
