"""A saved joint replay holds what was filled, and loads back as it was."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mets.algos import ALGO_ENV_KWARGS, BASELINES
from sb3_mets.envs import build_vec_env

BIG = dict(buffer_size=20_000, learning_starts=10_000, batch_size=16)  # 10,000 rows: ~340 MB if all were written


def _model(algo="qmix", seed=0):
    venv = build_vec_env(2, seed=seed, max_steps=15, agent_id=True, **ALGO_ENV_KWARGS[algo])
    return BASELINES[algo](env=venv, seed=seed, **BIG)


def _arrays(buf):
    return {name: getattr(buf, name) for name in buf._ROW_ARRAYS if getattr(buf, name) is not None}


@pytest.mark.parametrize("algo", ["qmix", "iql"])
def test_saved_replay_size_follows_what_was_filled(algo, tmp_path):
    model = _model(algo)
    model.learn(240)  # 40 joint rows of 2 copies
    model.save_replay_buffer(tmp_path / "a.pkl")
    model.learn(240, reset_num_timesteps=False)  # 80 rows
    model.save_replay_buffer(tmp_path / "b.pkl")
    buf = model.replay_buffer
    row_bytes = sum(a[0].nbytes for a in _arrays(buf).values())
    small, large = (tmp_path / "a.pkl").stat().st_size, (tmp_path / "b.pkl").stat().st_size
    assert buf.pos == 80 and not buf.full
    assert small < 45 * row_bytes + 200_000  # 41 rows and the terminal observations, not 10,000 rows
    assert 1.7 < large / small < 2.3  # twice the rows, about twice the file


def test_loaded_replay_gives_the_same_samples_and_fills_on_as_before(tmp_path):
    model = _model()
    model.learn(300)
    model.save_replay_buffer(tmp_path / "replay.pkl")
    other = _model(seed=1)
    other.load_replay_buffer(tmp_path / "replay.pkl")
    kept, loaded = model.replay_buffer, other.replay_buffer
    assert (loaded.pos, loaded.full, loaded.buffer_size) == (kept.pos, kept.full, kept.buffer_size)
    for name, array in _arrays(kept).items():
        assert getattr(loaded, name).shape == array.shape
        assert np.array_equal(getattr(loaded, name)[: kept.pos + 1], array[: kept.pos + 1]), name
        assert not getattr(loaded, name)[kept.pos + 1 :].any()
    assert loaded._terminal.keys() == kept._terminal.keys()
    np.random.seed(5)
    a = kept.sample(64)
    np.random.seed(5)
    b = loaded.sample(64)
    for x, y in zip(a, b):
        assert np.array_equal(x.numpy(), y.numpy())
    # both go on filling alike: the reloaded rows are real arrays with room for the rest of the buffer
    venv = build_vec_env(2, seed=9, max_steps=15, agent_id=True, **ALGO_ENV_KWARGS["qmix"])
    obs = venv.reset()
    for _ in range(20):
        actions = np.random.randint(0, 9, size=venv.num_envs)
        next_obs, rewards, dones, infos = venv.step(actions)
        for buf in (kept, loaded):
            buf.add(obs, next_obs, actions, rewards, dones, infos)
        obs = next_obs
    assert loaded.pos == kept.pos == 70
    for name, array in _arrays(kept).items():
        assert np.array_equal(getattr(loaded, name)[:71], array[:71]), name
