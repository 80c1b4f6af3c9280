"""A model loaded or flown as another algorithm is refused, naming both, through every path."""

from __future__ import annotations

import pytest

from sb3_mets.envs import build_vec_env

#: one pytest-xdist worker runs this module (with --dist loadgroup), so its module fixture is built once
pytestmark = pytest.mark.xdist_group("test_wrong_model")


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    """Untrained tiny models saved as the CLIs save them: mappo, ets_mappo, ippo (PPO with its records), and a
    plain PPO zip with no records."""
    from stable_baselines3 import PPO

    from sb3_mets.common.records.provenance import record_origin
    from sb3_mets.mappo import ETSMAPPO, MAPPO

    folder = tmp_path_factory.mktemp("models")
    kw = {"seed": 0, "agent_id": True, "max_steps": 20}
    MAPPO("MAPPOPolicy", build_vec_env(1, obs_type="dict", **kw), n_steps=20, seed=0).save(folder / "mappo.zip")
    ETSMAPPO("MAPPOPolicy", build_vec_env(1, obs_type="dict", gcla=True, **kw), n_steps=20, seed=0).save(folder / "ets.zip")
    ppo = PPO("MlpPolicy", build_vec_env(1, **kw), n_steps=20, batch_size=60, seed=0)
    ppo.save(folder / "plain_ppo.zip")
    record_origin(ppo, "ippo").save(folder / "ippo.zip")
    return folder


def test_a_zip_says_what_made_it(models):
    from sb3_mets.common.records.provenance import saved_data

    assert saved_data(models / "ets.zip")["sb3_mets_algo"] == "ets_mappo"
    data = saved_data(models / "ippo.zip")
    assert data["sb3_mets_algo"] == "ippo" and data["env_id"] == "METS-v1" and data["env_config"]["max_steps"] == 20


@pytest.mark.parametrize(
    "cls, zip_name, made",
    [("ETSMAPPO", "mappo.zip", "mappo"), ("MAPPO", "ets.zip", "ets_mappo"), ("MAPPO", "ippo.zip", "ippo")],
)
def test_load_as_another_algorithm_is_refused(models, cls, zip_name, made):
    import sb3_mets
    from sb3_mets.common.records.provenance import WrongModelError

    asked = {"ETSMAPPO": "ets_mappo", "MAPPO": "mappo"}[cls]
    with pytest.raises(WrongModelError) as info:
        getattr(sb3_mets, cls).load(models / zip_name)
    message = str(info.value)
    assert f"made by {made}" in message and f"not by {asked}" in message and f"not {cls}.load" in message
    assert getattr(sb3_mets, cls).load(models / {"mappo": "mappo.zip", "ets_mappo": "ets.zip"}[asked]).sb3_mets_algo == asked


CASES = [("ets_mappo", "mappo.zip", "mappo"), ("mappo", "ets.zip", "ets_mappo"), ("ippo", "mappo.zip", "mappo")]
CASES += [("mappo", "ippo.zip", "ippo"), ("ippo_masked", "ippo.zip", "ippo"), ("ippo_lstm", "ippo.zip", "ippo")]


@pytest.mark.parametrize("tool", ["enjoy", "evaluate", "export"])
@pytest.mark.parametrize("asked, zip_name, made", CASES)
def test_the_clis_refuse_with_both_names(models, capsys, tool, asked, zip_name, made):
    main = __import__(f"sb3_mets.{tool}", fromlist=["main"]).main
    assert main(["--algo", asked, "--model", str(models / zip_name), "--episodes", "1"][: 4 if tool == "export" else 6]) == 2
    err = capsys.readouterr().err
    assert f"made by {made}" in err and f"not by {asked}" in err and f"--algo {made}" in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_experiments_refuse_a_wrong_model(models, tmp_path):
    from sb3_mets.experiments.jobs import EvalJob
    from sb3_mets.runs import RunError

    with pytest.raises(RunError, match="made by ets_mappo .* not by mappo"):
        EvalJob("mappo", str(models / "ets.zip"), 1, (), 1, 0, str(tmp_path)).run()


def test_train_refuses_to_continue_another_algorithms_model(models, tmp_path, capsys, monkeypatch):
    from sb3_mets import train

    monkeypatch.chdir(tmp_path)
    assert train.main(["--algo", "ippo", "-i", str(models / "mappo.zip"), "-n", "60", "--eval-freq", "-1"]) == 2
    err = capsys.readouterr().err
    assert "made by mappo" in err and "not by ippo" in err and "Traceback" not in err
    assert not list((tmp_path / "logs").rglob("*.zip"))


def test_a_zip_without_records_is_refused(models, capsys):
    from sb3_mets import enjoy

    assert enjoy.main(["--algo", "ippo", "--model", str(models / "plain_ppo.zip"), "--episodes", "1"]) == 2
    err = capsys.readouterr().err
    assert "records no METS env id or scenario" in err and "record_origin" in err
