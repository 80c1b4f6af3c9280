"""The native VecEnv: equivalent to the SuperSuit path step for step, and a full SB3 VecEnv."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mets.envs import METRIC_KEYS, METSVecEnv, build_vec_env

SCENARIOS = [
    {},
    {"gcla": True},
    {"gcla": True, "obs_type": "dict", "agent_id": True},
    {"obs_type": "ego_dict", "n_uavs": 5, "grid_size": (17, 23), "n_targets": 9, "n_obstacles": 12},
    {
        "grid_size": (12, 9),
        "n_uavs": 4,
        "n_targets": 14,
        "n_obstacles": 6,
        "max_steps": 23,
        "escape_attempts": 2,
        "escape_move_prob": 1.0,
        "detect_radius": 1.5,
        "obstacle_radius": 2,
        "sensor_p": 0.8,
        "base": (5, 4),
    },
]


def _same(a, b) -> bool:
    if isinstance(a, dict):
        return set(a) == set(b) and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(np.asarray(a), np.asarray(b))
    return a == b or (isinstance(a, float) and np.isclose(a, b, rtol=1e-6))


@pytest.mark.parametrize("kwargs", SCENARIOS)
def test_equivalent_to_supersuit_step_for_step(kwargs):
    copies = 3
    native = build_vec_env(copies, seed=11, vec_env="native", **kwargs)
    superv = build_vec_env(copies, seed=11, vec_env="supersuit", **kwargs)
    assert native.observation_space == superv.observation_space and native.num_envs == superv.num_envs
    assert _same(native.reset(), superv.reset())
    rng = np.random.default_rng(5)
    max_steps = kwargs.get("max_steps", 50)
    episodes = 0
    for _ in range(4 * max_steps):  # four episodes per copy, auto-resets included
        actions = rng.integers(0, 9, native.num_envs)
        o1, r1, d1, i1 = native.step(actions)
        o2, r2, d2, i2 = superv.step(actions)
        assert _same(o1, o2) and np.array_equal(r1, r2) and np.array_equal(d1, d2)
        for a, b in zip(i1, i2):
            a = {k: v for k, v in a.items() if k != "episode"}
            b = {k: v for k, v in b.items() if k != "episode"}
            assert _same(a, b)
        episodes += int(d1[:: native.num_envs // copies].sum())
        for a, b in zip(i1, i2):
            if "episode" in a:
                assert a["episode"]["r"] == b["episode"]["r"] and a["episode"]["l"] == b["episode"]["l"]
                assert all(_same(a["episode"][k], b["episode"][k]) for k in METRIC_KEYS)
    assert episodes == 4 * copies


def test_native_reports_truncation_metrics_and_resets():
    venv = METSVecEnv(2, seed=0, max_steps=4)
    venv.reset()
    for _ in range(4):
        obs, rewards, dones, infos = venv.step(np.full(6, 7))
    assert dones.all() and rewards.dtype == np.float32
    for info in infos:
        assert info["TimeLimit.truncated"] is True and info["length"] == 4
        assert info["terminal_observation"].shape == (487,)
        assert set(METRIC_KEYS) <= set(info)
    assert np.allclose(obs[:, :400], 0.5)
    assert venv.get_attr("step_count") == [0] * 6


def test_native_seed_reset_and_attributes():
    venv = METSVecEnv(3, gcla=True)
    first = venv.reset() if venv.seed(4) else None
    venv.step(np.zeros(9, dtype=int))
    venv.seed(4)
    assert np.array_equal(venv.reset(), first)
    assert len(venv.get_attr("config")) == 9 and venv.get_attr("config")[0].gcla
    maps = venv.get_attr("belief_map", indices=[0, 3])
    assert maps[0].shape == (20, 20)
    metrics = venv.env_method("metrics", indices=[2, 5])
    assert [m["length"] for m in metrics] == [0, 0]
    assert venv.env_is_wrapped(object) == [False] * 9
    with pytest.raises(AttributeError):
        venv.set_attr("config", None)
    with pytest.raises(ValueError, match="one per slot"):
        venv.step(np.zeros(4, dtype=int))
    with pytest.raises(ValueError, match="action 9 is invalid"):
        venv.step(np.full(9, 9))


def test_native_render():
    venv = METSVecEnv(2, seed=1, render_mode="rgb_array")
    venv.reset()
    for _ in range(5):
        venv.step(np.random.randint(0, 9, 6))
    image = venv.render()
    assert image.ndim == 3 and image.dtype == np.uint8
    images = venv.get_images()
    assert len(images) == 6 and np.array_equal(images[0], image) and not np.array_equal(images[0], images[3])
    assert METSVecEnv(1).render() is None


def test_make_vec_env_rejects_unknown_kind():
    with pytest.raises(ValueError, match="vec_env='gpu' is invalid"):
        build_vec_env(1, vec_env="gpu")


_TORCH_FREE = """
import sys
import numpy as np
from sb3_mets.envs import METSBatchEnv
env = METSBatchEnv(8, seed=3, obs_type="dict")
obs = env.reset()
ends = 0
for _ in range(120):
    obs, rewards, dones, infos = env.step(np.random.default_rng(0).integers(0, 9, env.num_envs))
    ends += int(dones.sum())
assert ends == 2 * env.num_envs, ends  # two time-limit ends of 50 steps in 120
print(sorted(m for m in ("torch", "stable_baselines3", "supersuit") if m in sys.modules), obs["state"].shape)
"""


@pytest.mark.slow
def test_batch_env_runs_without_sb3_or_torch():
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", _TORCH_FREE], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.split("\n")[0] == "[] (24, 7, 20, 20)", out.stdout + out.stderr


@pytest.mark.parametrize("kwargs", SCENARIOS[1:3])
def test_batch_env_is_the_vec_env_without_sb3s_base(kwargs):
    from sb3_mets.envs import METSBatchEnv

    batch, vec = METSBatchEnv(3, seed=9, **kwargs), METSVecEnv(3, seed=9, **kwargs)
    from stable_baselines3.common.vec_env import VecEnv

    assert isinstance(vec, VecEnv) and not isinstance(batch, VecEnv) and batch.num_envs == vec.num_envs
    assert _same(batch.reset(), vec.reset())
    rng = np.random.default_rng(4)
    for _ in range(60):
        actions = rng.integers(0, 9, batch.num_envs)
        for a, b in zip(batch.step(actions), vec.step(actions)):
            assert all(_same(x, y) for x, y in zip(a, b)) if isinstance(a, list) else _same(a, b)
    assert batch.get_attr("step_count") == vec.get_attr("step_count")
