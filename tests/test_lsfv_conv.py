"""The convolutional actor of ``ets_mappo_conv``: it reads the LSFV window where the observation has it, keeps
its place in the saved model, and refuses a window it cannot read."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from sb3_mets.common.nets.lsfv_conv import LSFVConvActorNet, lsfv_window
from sb3_mets.envs import build_vec_env, mets_v1
from sb3_mets.mappo import ETSMAPPO, ETSMAPPOConv
from sb3_mets.mappo.policies import MAPPOPolicy


def test_window_planes_are_the_uavs_lsfv_window():
    env = mets_v1.parallel_env(gcla=True, agent_id=True)
    obs, _ = env.reset(seed=3)
    for _ in range(6):  # some cells scanned, some obstacles known
        obs, *_ = env.step({agent: 1 + k for k, agent in enumerate(env.agents)})
    start, side = lsfv_window(env.config)
    assert (start, side) == (env.config.n_cells, 2 * env.config.obstacle_radius + 1)
    net = LSFVConvActorNet(len(obs[env.agents[0]]), (start, side))
    flat = th.as_tensor(np.stack([obs[a] for a in env.agents]))
    blocked, entropy = net.window_planes(flat).unbind(1)
    r = side // 2
    for k, (x, y) in enumerate(env.core.uav_xy[0]):
        # off the map, the window blocks: row dx, column dy (dx-major) hold cell (x + dx - r, y + dy - r)
        rows, cols = np.arange(side)[:, None] + x - r, np.arange(side)[None, :] + y - r
        off_map = (rows < 0) | (rows >= env.config.grid_size[0]) | (cols < 0) | (cols >= env.config.grid_size[1])
        assert blocked[k].numpy()[off_map].all()
        inside = ~off_map  # on the map, the window blocks where the UAVs know an obstacle
        known = env.core.obstacles.known[0, : env.config.n_cells].reshape(env.config.grid_size)
        rows_in, cols_in = np.broadcast_to(rows, off_map.shape)[inside], np.broadcast_to(cols, off_map.shape)[inside]
        assert np.array_equal(blocked[k].numpy()[inside], known[rows_in, cols_in].astype(np.float32))
        window = flat[k, start : start + side * side].reshape(side, side)
        assert th.equal(entropy[k], th.where(blocked[k] > 0, 0.0, window))
        assert (entropy[k] >= 0).all() and (entropy[k] <= 1).all()


def test_conv_actor_is_saved_with_its_window_and_loads_without_env(tmp_path):
    venv = build_vec_env(2, seed=0, obs_type="dict", gcla=True, agent_id=True, max_steps=15)
    model = ETSMAPPOConv("MAPPOPolicy", venv, n_steps=20, batch_size=120, n_epochs=2, seed=0).learn(240)
    assert isinstance(model.policy.actor_net, LSFVConvActorNet)
    assert model.policy_kwargs["lsfv_window"] == lsfv_window(venv.get_attr("config")[0]) == (400, 9)
    model.save(tmp_path / "m.zip")
    loaded = ETSMAPPOConv.load(tmp_path / "m.zip")  # no env: the window comes from the saved policy_kwargs
    obs = venv.reset()
    assert np.array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    # the paper's ETS-MAPPO keeps the plain MLP actor
    plain = ETSMAPPO("MAPPOPolicy", venv, n_steps=20, batch_size=120, seed=0)
    assert not isinstance(plain.policy.actor_net, LSFVConvActorNet) and "lsfv_window" not in plain.policy_kwargs


def test_conv_actor_refuses_a_window_it_cannot_read():
    venv = build_vec_env(1, seed=0, obs_type="dict", gcla=True, max_steps=15)
    space, action_space = venv.observation_space, venv.action_space
    with pytest.raises(ValueError, match=r"needs lsfv_window=\(start, side\)"):
        MAPPOPolicy(space, action_space, lambda _: 5e-4, lsfv_conv_channels=8)
    with pytest.raises(ValueError, match="inside the observation"):
        MAPPOPolicy(space, action_space, lambda _: 5e-4, lsfv_conv_channels=8, lsfv_window=(480, 9))
