"""Env versions: METS-v0 is retired. Asking for it raises an error naming METS-v1, and a model trained on it
(one whose saved data says METS-v0, or one without the record) refuses to load, naming the version."""

from __future__ import annotations

import io
import json
import subprocess
import sys
import zipfile

import gymnasium
import pytest

import sb3_mets
from sb3_mets.common.records.provenance import env_version_problem
from sb3_mets.envs import build_vec_env
from sb3_mets.envs.registration import ENV_ID, EnvVersionError, env_module

#: one pytest-xdist worker runs this module (with --dist loadgroup), so its module fixture is built once
pytestmark = pytest.mark.xdist_group("test_env_version")


def _run(module, *args, cwd):
    return subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True, cwd=cwd, timeout=300)


def test_the_present_id():
    assert ENV_ID == "METS-v1"
    assert sb3_mets.make("METS-v1").metadata["name"] == "mets_v1"
    assert gymnasium.make("METS-v1").unwrapped.config.n_uavs == 3


@pytest.mark.parametrize("ask", [sb3_mets.make, env_module])
def test_retired_id_refused_by_make_and_env_module(ask):
    with pytest.raises(EnvVersionError, match="'METS-v0' is retired.*use 'METS-v1'") as info:
        ask("METS-v0")
    assert isinstance(info.value, ValueError) and isinstance(info.value, gymnasium.error.DeprecatedEnv)


@pytest.mark.filterwarnings("ignore:.*out of date:DeprecationWarning")
def test_retired_id_refused_by_gymnasium_make():
    assert "METS-v0" not in gymnasium.registry and "METS-v1" in gymnasium.registry
    with pytest.raises(gymnasium.error.DeprecatedEnv, match="version v0 for `METS` is deprecated. Please use `METS-v1`"):
        gymnasium.make("METS-v0")


def test_retired_id_refused_by_enjoy(run_cli):
    code, _, err = run_cli("sb3_mets.enjoy", "--env", "METS-v0", "--algo", "lawnmower", "--episodes", "1")
    assert code == 2 and "Traceback" not in err
    assert "--env 'METS-v0' is retired" in err and "use 'METS-v1' instead" in err


@pytest.mark.parametrize("tool", ["evaluate", "export"])
def test_retired_id_refused_by_evaluate_and_export(tool, capsys):
    main = __import__(f"sb3_mets.{tool}", fromlist=["main"]).main
    with pytest.raises(SystemExit) as info:
        main(["--env", "METS-v0", "--algo", "mappo", "--model", "m.zip"])
    assert info.value.code == 2
    assert "--env 'METS-v0' is retired" in capsys.readouterr().err


def test_retired_id_refused_by_train(tmp_path, capsys):
    from sb3_mets.train import main

    assert main(["--algo", "mappo", "--env", "METS-v0", "-f", str(tmp_path / "logs")]) == 2
    err = capsys.readouterr().err
    assert "--env 'METS-v0' is retired" in err and "use 'METS-v1' instead" in err
    assert not (tmp_path / "logs").exists()
    run = tmp_path / "logs" / "mappo" / "METS-v0_1"  # a run folder of METS-v0
    (run / "METS-v0").mkdir(parents=True)
    assert main(["--resume", str(run)]) == 2
    assert "trained on METS-v0, whose rules were retired; train a new run on METS-v1" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------- saved models
@pytest.fixture(scope="module")
def models(tmp_path_factory):
    """A tiny MAPPO model saved on METS-v1, and copies whose saved data says METS-v0 or has no env id."""
    from sb3_mets.mappo import MAPPO

    folder = tmp_path_factory.mktemp("models")
    venv = build_vec_env(1, seed=0, obs_type="dict", agent_id=True, max_steps=20)
    MAPPO("MAPPOPolicy", venv, n_steps=20, batch_size=60, n_epochs=1, seed=0).save(folder / "v1.zip")
    _edit_data(folder / "v1.zip", folder / "v0.zip", lambda data: data.update(env_id="METS-v0"))
    _edit_data(folder / "v1.zip", folder / "no_record.zip", lambda data: data.pop("env_id"))
    return folder


def _edit_data(src, dst, edit):
    """Copy the SB3 .zip ``src`` to ``dst`` with ``edit`` applied to its JSON ``data``."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            content = zin.read(item.filename)
            if item.filename == "data":
                data = json.loads(content)
                edit(data)
                content = json.dumps(data, indent=4).encode()
            zout.writestr(item, content)


def saved_data(path):
    with zipfile.ZipFile(path) as archive:
        return json.loads(archive.read("data"))


def test_a_model_records_its_env_id_and_loads(models):
    from sb3_mets.mappo import MAPPO

    assert saved_data(models / "v1.zip")["env_id"] == "METS-v1"
    assert MAPPO.load(models / "v1.zip").env_id == "METS-v1"
    assert MAPPO.load(io.BytesIO((models / "v1.zip").read_bytes())).env_id == "METS-v1"
    assert MAPPO.load(models / "v1").env_id == "METS-v1"  # SB3 adds the suffix


@pytest.mark.parametrize("name", ["v0.zip", "no_record.zip"])
def test_a_model_of_metsv0_refuses_to_load(models, name):
    from sb3_mets.mappo import MAPPO

    message = "this model was trained on METS-v0, whose rules were retired; METS-v1 has other rules"
    with pytest.raises(EnvVersionError, match=message + ".*retrain it on METS-v1"):
        MAPPO.load(models / name)
    venv = build_vec_env(1, seed=0, obs_type="dict", agent_id=True, max_steps=20)  # with an env as well: not a shape error
    with pytest.raises(EnvVersionError, match=message):
        MAPPO.load(models / name, env=venv)
    buffer = io.BytesIO((models / name).read_bytes())
    with pytest.raises(EnvVersionError, match=message):
        MAPPO.load(buffer)


def test_enjoy_evaluate_export_refuse_a_metsv0_model(models, tmp_path, capsys, run_cli):
    from sb3_mets import evaluate, export

    code, _, err = run_cli("sb3_mets.enjoy", "--algo", "mappo", "--model", str(models / "v0.zip"), "--episodes", "1")
    assert code == 2 and "Traceback" not in err
    assert "trained on METS-v0, whose rules were retired" in err and "not a readable" not in err
    for main in (evaluate.main, export.main):
        assert main(["--algo", "mappo", "--model", str(models / "no_record.zip"), "--out", str(tmp_path / "x")]) == 2
        err = capsys.readouterr().err
        assert "trained on METS-v0, whose rules were retired" in err and "retrain it on METS-v1" in err
    assert not list(tmp_path.glob("x*"))


def test_train_refuses_to_continue_a_metsv0_model(models, tmp_path, run_cli):
    code, _, err = run_cli("sb3_mets.train", "--algo", "mappo", "-i", str(models / "v0.zip"), "-f", "logs", "-n", "60")
    assert code == 2 and "Traceback" not in err
    assert "trained on METS-v0, whose rules were retired" in err
    assert not (tmp_path / "logs" / "mappo").exists()  # no empty run nor algorithm folder left


def test_env_version_problem():
    config = {"grid_size": [20, 20]}
    assert env_version_problem({"env_config": config, "env_id": "METS-v1"}) is None
    assert env_version_problem({"env_config": None}) is None  # not a METS model: nothing to check
    assert "trained on METS-v0" in env_version_problem({"env_config": config})
    assert "trained on METS-v0" in env_version_problem({"env_config": config, "env_id": "METS-v0"})
    assert "'METS-v7', which this sb3_mets does not know; allowed: METS-v1" in env_version_problem(
        {"env_config": config, "env_id": "METS-v7"}
    )


@pytest.mark.slow
def test_import_sb3_mets_needs_no_torch_and_gives_the_sb3_family_names():
    code = (
        "import sys\n"
        "import sb3_mets\n"
        "assert 'torch' not in sys.modules, 'import sb3_mets imported torch'\n"
        "from sb3_mets import ETSMAPPO, GreedyEntropy, make_vec_env\n"
        "from sb3_mets import MAPPO, STEEMAPPO, GCLAMAPPO, QMIX, IQL, MADDPG, MATD3\n"
        "from sb3_mets.mappo import ETSMAPPO as E\n"
        "assert ETSMAPPO is E and make_vec_env.__module__ == 'sb3_mets.runs.vec_env'\n"
        "assert {'ETSMAPPO', 'QMIX', 'make_vec_env'} <= set(sb3_mets.__all__) <= set(dir(sb3_mets))\n"
        "try:\n"
        "    sb3_mets.PPO\n"
        "except AttributeError:\n"
        "    pass\n"
        "else:\n"
        "    raise SystemExit('sb3_mets.PPO should not exist')\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
