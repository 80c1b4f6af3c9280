"""The package as pip installs it: the sdist and the wheel build and pass ``twine check``, and the wheel, installed into
a fresh virtualenv and run outside the checkout, finds its Zoo configs, trains, resumes, evaluates, flies and exports."""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys
import sysconfig
import zipfile

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent


def _run(*cmd, cwd, env=None, timeout=600):
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))}\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"
    return proc.stdout


@pytest.fixture(scope="module")
def dist(tmp_path_factory):
    """The sdist and the wheel, built by ``python -m build`` (the wheel from the sdist, as PyPI's users get it)."""
    out = tmp_path_factory.mktemp("dist")
    _run(sys.executable, "-m", "build", "--no-isolation", "--outdir", str(out), str(ROOT), cwd=out)
    (wheel,) = out.glob("sb3_mets-*.whl")
    (sdist,) = out.glob("sb3_mets-*.tar.gz")
    return wheel, sdist


@pytest.mark.slow
def test_the_distributions_carry_the_zoo_configs_and_pass_twine(dist):
    wheel, sdist = dist
    configs = sorted(p.name for p in (ROOT / "zoo_configs").glob("*.yml"))
    with zipfile.ZipFile(wheel) as z:
        shipped = sorted(pathlib.PurePosixPath(n).name for n in z.namelist() if n.startswith("sb3_mets/zoo_configs/"))
    assert shipped == sorted([*configs, "README.md"])
    report = _run(sys.executable, "-m", "twine", "check", "--strict", str(wheel), str(sdist), cwd=wheel.parent)
    assert report.count("PASSED") == 2


@pytest.mark.slow
def test_the_installed_wheel_trains_outside_the_checkout(dist, tmp_path):
    wheel, _ = dist
    venv = tmp_path / "venv"
    _run(sys.executable, "-m", "venv", "--without-pip", str(venv), cwd=tmp_path)
    python = venv / "bin" / "python"
    # the package from the wheel alone; its dependencies (torch and the rest, minutes to install) from this
    # interpreter's site-packages, put on the new one's path after its own site-packages (a plain path entry: the
    # editable install's finder there is not loaded)
    site = pathlib.Path(
        _run(str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))", cwd=tmp_path).strip()
    )
    (site / "dependencies.pth").write_text(sysconfig.get_path("purelib") + "\n")
    _run(
        sys.executable,
        "-m",
        "pip",
        "--python",
        str(python),
        "install",
        "--no-deps",
        "--no-index",
        "-q",
        str(wheel),
        cwd=tmp_path,
    )
    work = tmp_path / "work"
    work.mkdir()
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": ""}
    where = _run(str(python), "-c", "import sb3_mets; print(sb3_mets.__file__)", cwd=work, env=env).strip()
    assert where.startswith(str(site))

    def cli(module, *args):
        return _run(str(python), "-m", f"sb3_mets.{module}", *args, cwd=work, env=env)

    tiny = ["-params", "n_envs:2", "n_steps:50", "batch_size:300", "n_epochs:1"]
    out = cli("train", "--algo", "mappo", "-n", "600", "--seed", "1", "--eval-freq", "600", "--eval-episodes", "1", *tiny)
    assert "Loading hyperparameters from: " in out and "mappo.yml" in out
    cli("train", "--resume", "logs/mappo/METS-v1_1", "-n", "1200")
    assert "total_timesteps" in (work / "logs" / "mappo" / "METS-v1_1" / "progress.csv").read_text()
    cli("evaluate", "--algo", "mappo", "--exp-id", "1", "--episodes", "2", "--seed", "1000")
    assert (work / "evaluation" / "mappo_METS-v1_1_seed1000.json").is_file()
    cli("enjoy", "--algo", "mappo", "--exp-id", "1", "--episodes", "1")
    assert "agree" in cli("export", "--algo", "mappo", "--exp-id", "1")
    assert (work / "actor.onnx").is_file()
