"""EGO-MAPPO (docs/algorithms.md, "EGO-MAPPO"): trained over scenario ranges, the same saved model flies any team
and map in them, through evaluate, the Python API and its ONNX export; outside them it is refused in one line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sb3_mets import make_vec_env
from sb3_mets.mappo import EgoMAPPO

TINY = ["n_envs:7", "n_steps:10", "batch_size:350", "n_epochs:1", "critic_epochs:1", "imitation_timesteps:0"]
RANGES = "env_kwargs:dict(scenario_ranges={'n_uavs': [2, 8], 'map_side': [15, 40]})"


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny ego_mappo run, trained by the CLI over teams of 2..8 on maps of side 15..40."""
    import contextlib
    import io
    import os

    from sb3_mets.train import main

    folder = tmp_path_factory.mktemp("ego")
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            code = main(["--algo", "ego_mappo", "-n", "1400", "--seed", "2", "--eval-freq", "-1", "-params", *TINY, RANGES])
    finally:
        os.chdir(cwd)
    assert code == 0
    return folder


def _model(folder):
    return EgoMAPPO.load(folder / "logs" / "ego_mappo" / "METS-v1_1" / "METS-v1.zip", device="cpu")


def test_the_model_records_its_base_scenario_and_its_ranges(trained):
    model = _model(trained)
    assert model.num_timesteps == 1400  # 4 rollouts of 10 steps x 35 slots (7 teams of 2..8 UAVs)
    assert "scenario_ranges" not in model.env_config or model.env_config["scenario_ranges"] is None
    assert model.env_config["n_uavs"] == 3 and model.env_config["obs_type"] == "ego_dict"
    assert model.scenario_ranges["n_uavs"] == [2, 8] and model.scenario_ranges["map_side"] == [15, 40]
    assert model.mask_known_obstacles and not model.policy.team_critic


@pytest.mark.parametrize("scenario", [["n_uavs:4", "grid_size:[30,30]"], ["n_uavs:8", "grid_size:[40,40]", "max_steps:100"]])
def test_evaluate_flies_exactly_the_scenario_asked(trained, run_cli, scenario):
    import csv
    import os

    os.chdir(trained)
    code, out, err = run_cli(
        "sb3_mets.evaluate", "--algo", "ego_mappo", "--episodes", "2", "--out", "ev", "--env-kwargs", *scenario
    )
    assert code == 0, err
    flown = json.loads((trained / "ev.json").read_text())["env_kwargs"]
    asked = {k: json.loads(v) for k, v in (item.split(":", 1) for item in scenario)}
    assert {k: flown[k] for k in asked} == asked and not flown.get("scenario_ranges")
    with open(trained / "ev_episodes.csv") as f:
        lengths = {int(float(row["length"])) for row in csv.DictReader(f)}
    assert lengths == {asked.get("max_steps", 50)}


@pytest.mark.parametrize(
    "scenario, message",
    [
        (["n_uavs:9"], "n_uavs=9 is outside the model's range 2..8 (the scenarios it was trained on)."),
        (["grid_size:[50,50]"], "grid_size=[50, 50] is outside the model's range: square maps of side 15..40"),
        (["ego_canvas:9"], "ego_canvas 11 in the model vs 9 asked"),
    ],
)
def test_a_scenario_outside_the_ranges_is_refused_in_one_line(trained, run_cli, scenario, message):
    import os

    os.chdir(trained)
    code, _, err = run_cli("sb3_mets.evaluate", "--algo", "ego_mappo", "--episodes", "1", "--env-kwargs", *scenario)
    assert code == 2 and "Traceback" not in err
    (line,) = err.strip().splitlines()
    assert message in line


def test_one_model_acts_for_any_team_and_map_from_python(trained):
    model = _model(trained)
    for n_uavs, side in ((2, 15), (6, 30), (8, 40)):
        venv = make_vec_env(2, seed=0, **{**model.env_config, "n_uavs": n_uavs, "grid_size": [side, side]})
        assert venv.num_envs == 2 * n_uavs
        obs = venv.reset()
        masks = venv.env_method("action_masks")
        actions, _ = model.predict(obs, deterministic=True, action_masks=np.stack(masks))
        assert actions.shape == (2 * n_uavs,) and all(m[a] for m, a in zip(masks, actions))


def test_the_onnx_actor_flies_other_teams_and_refuses_outside_the_ranges(trained, run_cli):
    import os

    pytest.importorskip("onnxruntime")
    from sb3_mets.deploy import OnnxActor

    os.chdir(trained)
    code, out, err = run_cli("sb3_mets.export", "--algo", "ego_mappo")
    assert code == 0, err
    assert "agree on 100.00%" in out
    actor = OnnxActor("actor.onnx")
    assert actor.layout["env_config"]["obs_type"] == "ego" and actor.layout["scenario_ranges"]["n_uavs"] == [2, 8]
    env = actor.make_env(1, seed=0, n_uavs=5, grid_size=[25, 25])
    obs = env.reset()
    actions, _ = actor.predict(obs, action_masks=env.action_masks())
    assert actions.shape == (5,)
    with pytest.raises(ValueError, match="n_uavs=9 is outside the model's range 2..8"):
        actor.make_env(1, n_uavs=9)
