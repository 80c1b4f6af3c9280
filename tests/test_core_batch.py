"""The batched core: n copies stepped together equal n one-copy cores with the same seeds and actions."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mets.envs import METSConfig
from sb3_mets.envs.core import METSCore

ARRAYS = (
    "belief",
    "entropy_map",
    "known_obstacles",
    "scanned",
    "uav_xy",
    "target_xy",
    "target_state",
    "found",
    "escape_left",
    "attempts_left",
    "ep_reward",
    "ep_collisions",
    "ep_first",
    "ep_again",
    "ep_false",
    "t",
)


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"gcla": True}, {"grid_size": (12, 9), "n_uavs": 4, "n_targets": 20, "escape_attempts": 3, "escape_move_prob": 1.0}],
)
def test_batch_equals_single_copies(kwargs):
    cfg = METSConfig(max_steps=15, **kwargs)
    B = 5
    batch = METSCore(cfg, B)
    batch.seed(100)
    batch.reset()
    singles = [METSCore(cfg, 1) for _ in range(B)]
    for i, core in enumerate(singles):
        core.seed([100 + i])
        core.reset()
    rng = np.random.default_rng(0)
    for step in range(45):  # three episodes, resetting copies as they finish
        actions = rng.integers(0, 9, (B, cfg.n_uavs))
        reward, done = batch.step(actions)
        for i, core in enumerate(singles):
            r, d = core.step(actions[i : i + 1])
            assert r[0] == pytest.approx(reward[i]) and d[0] == done[i]
            for name in ARRAYS:
                assert np.array_equal(getattr(core, name)[0], getattr(batch, name)[i]), (step, i, name)
        assert np.array_equal(batch.observations()[2], singles[2].observations()[0])
        if done.any():
            for i in np.flatnonzero(done):
                assert batch.metrics(i) == singles[i].metrics(0)
                singles[i].reset()
            batch.reset(np.flatnonzero(done))


def test_batch_reset_of_some_copies_leaves_others():
    core = METSCore(METSConfig(), 3)
    core.seed(0)
    core.reset()
    core.step(np.full((3, 3), 2))
    before = core.belief[1].copy()
    core.reset([0, 2])
    assert np.array_equal(core.belief[1], before) and core.t.tolist() == [0, 1, 0]
    assert (core.belief[0] == 0.5).all()
