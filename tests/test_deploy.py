"""ONNX export and the torch-free OnnxActor: the same actions as the SB3 model."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from sb3_mets.algos import ALGO_ENV_KWARGS, ALGOS
from sb3_mets.envs import build_vec_env
from sb3_mets.mappo import MAPPO_VARIANTS
from sb3_mets.runs.onnx_export import export_actor, sample_observations

pytest.importorskip("onnxruntime")


def _model(algo):
    kwargs = {"max_steps": 12, "agent_id": True, **ALGO_ENV_KWARGS[algo]}
    venv = build_vec_env(2, seed=0, **kwargs)
    if algo in MAPPO_VARIANTS:
        model = ALGOS[algo]("MAPPOPolicy", venv, n_steps=10, batch_size=60, n_epochs=1, seed=0).learn(60)
    else:
        model = ALGOS[algo](env=venv, buffer_size=200, learning_starts=30, batch_size=16, seed=0).learn(90)
    return model, {k: v for k, v in model.env_config.items()}


@pytest.mark.parametrize("algo", ["mappo", "ets_mappo", "ets_mappo_conv", "iql", "qmix", "maddpg"])
def test_onnx_actor_gives_the_models_actions(algo, tmp_path):
    from sb3_mets.deploy import OnnxActor

    model, env_kwargs = _model(algo)
    onnx_path, json_path = export_actor(model, str(tmp_path / "actor.onnx"), algo, env_kwargs)
    obs = sample_observations(env_kwargs, 3000, seed=4)
    obs = np.concatenate([obs, np.random.default_rng(0).uniform(-1, 1, (1000, obs.shape[1])).astype(np.float32)])
    actor = OnnxActor(onnx_path)
    assert np.array_equal(actor.predict(obs)[0], model.predict(obs, deterministic=True)[0])
    assert actor.act(obs[5]) == int(model.predict(obs[5], deterministic=True)[0])
    with open(json_path) as f:
        layout = json.load(f)
    assert layout["input"]["shape"] == [None, obs.shape[1]] and len(layout["actions"]) == 9
    assert layout["observation_layout"]["belief"] == [0, 400] and layout["env_config"]["max_steps"] == 12
    with pytest.raises(ValueError, match=r"allowed: \(n, "):
        actor.predict(obs[:, :10])
    with pytest.raises(ValueError, match="NaN"):
        actor.predict(np.full_like(obs[:2], np.nan))


def test_a_masked_actor_chooses_among_the_allowed_moves_as_the_model_does(tmp_path):
    from sb3_mets.deploy import OnnxActor

    venv = build_vec_env(2, seed=0, max_steps=12, agent_id=True, **ALGO_ENV_KWARGS["stee_mappo_masked"])
    model = ALGOS["stee_mappo_masked"]("MAPPOPolicy", venv, n_steps=10, batch_size=60, n_epochs=1, seed=0).learn(60)
    env_kwargs = dict(model.env_config)
    onnx_path, _ = export_actor(model, str(tmp_path / "actor.onnx"), "stee_mappo_masked", env_kwargs)
    actor = OnnxActor(onnx_path)
    assert actor.trained_with_action_masks
    obs = sample_observations(env_kwargs, 500, seed=4)
    masks = np.random.default_rng(1).random((len(obs), 9)) < 0.4
    masks[:, 8] = True  # "stay" is always allowed
    actions = actor.predict(obs, action_masks=masks)[0]
    assert masks[np.arange(len(obs)), actions].all()
    assert np.array_equal(actions, model.predict(obs, deterministic=True, action_masks=masks)[0])
    only_stay = np.eye(9, dtype=bool)[8]
    assert actor.act(obs[0], action_mask=only_stay) == 8


@pytest.mark.slow
def test_deploy_needs_neither_torch_nor_pickle(tmp_path):
    model, env_kwargs = _model("mappo")
    onnx_path, _ = export_actor(model, str(tmp_path / "actor.onnx"), "mappo", env_kwargs)
    obs = sample_observations(env_kwargs, 50)
    np.save(tmp_path / "obs.npy", obs)
    code = (
        "import sys, numpy as np\n"
        "import pickle\n"
        "pickle.loads = pickle.load = None  # any unpickling would fail\n"
        "from sb3_mets.deploy import OnnxActor\n"
        f"a = OnnxActor({onnx_path!r})\n"
        f"print(a.predict(np.load({str(tmp_path / 'obs.npy')!r}))[0].tolist())\n"
        "print('torch' in sys.modules, 'stable_baselines3' in sys.modules)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    actions, modules = proc.stdout.strip().splitlines()
    assert json.loads(actions) == model.predict(obs, deterministic=True)[0].tolist()
    assert modules == "False False"


@pytest.mark.slow
def test_export_cli(tmp_path):
    model, _ = _model("iql")
    model.save(tmp_path / "m.zip")
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "sb3_mets.export",
            "--algo",
            "iql",
            "--model",
            str(tmp_path / "m.zip"),
            "--out",
            str(tmp_path / "out" / "iql.onnx"),
            "--check",
            "300",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "agree on 100.00% of 300" in proc.stdout
    assert (tmp_path / "out" / "iql.onnx").is_file() and (tmp_path / "out" / "iql.json").is_file()
    bad = subprocess.run(
        [sys.executable, "-m", "sb3_mets.export", "--algo", "lawnmower"], capture_output=True, text=True, timeout=120
    )
    assert bad.returncode == 2 and "planner" in bad.stderr and "Traceback" not in bad.stderr


@pytest.mark.slow
def test_onnx_actor_flies_the_batch_env_without_torch(tmp_path):
    # README's torch-free simulation: the exported actor on METSBatchEnv, against the SB3 model on METSVecEnv
    from sb3_mets.envs import METSVecEnv

    model, env_kwargs = _model("mappo")
    onnx_path, _ = export_actor(model, str(tmp_path / "actor.onnx"), "mappo", env_kwargs)
    code = (
        "import json, sys, numpy as np\n"
        "from sb3_mets.deploy import OnnxActor\n"
        "from sb3_mets.envs import METSBatchEnv\n"
        f"actor = OnnxActor({onnx_path!r})\n"
        f"env = METSBatchEnv(4, seed=1000, **json.loads({json.dumps(json.dumps(env_kwargs))}))\n"
        "obs, total = env.reset(), 0.0\n"
        "for _ in range(30):\n"
        "    obs, rewards, dones, infos = env.step(actor.predict(obs)[0])\n"
        "    total += float(rewards.sum())\n"
        "print(repr(total), 'torch' in sys.modules, 'stable_baselines3' in sys.modules)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    total, torch_in, sb3_in = proc.stdout.split()
    venv = METSVecEnv(4, seed=1000, **env_kwargs)
    obs, expected = venv.reset(), 0.0
    for _ in range(30):
        obs, rewards, dones, infos = venv.step(model.predict(obs, deterministic=True)[0])
        expected += float(rewards.sum())
    assert float(total) == expected and (torch_in, sb3_in) == ("False", "False")
