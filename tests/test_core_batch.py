"""The batched core: n copies stepped together equal n one-copy cores with the same seeds and actions."""

from __future__ import annotations

from operator import attrgetter

import numpy as np
import pytest

from sb3_mets.envs import METSConfig
from sb3_mets.envs.belief import entropy
from sb3_mets.envs.core import METSCore

ARRAYS = (
    "tepm.belief",
    "tepm.entropy",
    "tepm.lsfv_padded",
    "obstacles.known",
    "scanned",
    "uav_xy",
    "targets.xy",
    "targets.state",
    "targets.found",
    "targets.escape_left",
    "targets.attempts_left",
    "tally.reward",
    "tally.collisions",
    "tally.first",
    "tally.again",
    "tally.false_alarms",
    "tally.escapes",
    "tally.first_before_escape",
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
                assert np.array_equal(attrgetter(name)(core)[0], attrgetter(name)(batch)[i]), (step, i, name)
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
    before = core.tepm.belief[1].copy()
    core.reset([0, 2])
    assert np.array_equal(core.tepm.belief[1], before) and core.t.tolist() == [0, 1, 0]
    assert (core.tepm.belief[0] == 0.5).all()


class _StepDraws:
    """A generator wrapper without ``bit_generator.advance``: the core then draws each step's values itself."""

    def __init__(self, seed: int) -> None:
        self.g = np.random.default_rng(seed)

    def random(self, out):
        return self.g.random(out=out)

    def choice(self, *args, **kwargs):
        return self.g.choice(*args, **kwargs)


@pytest.mark.parametrize("max_steps", [50, 7, 130])
def test_chunked_draws_equal_step_by_step_draws(max_steps):
    # the core draws up to 64 steps of values per copy at once; resets before a chunk is used up (early,
    # by hand) rewind the generator, so trajectories equal those of one draw per step, reset for reset
    cfg = METSConfig(max_steps=max_steps, gcla=True)
    B = 4
    chunked, stepwise = METSCore(cfg, B), METSCore(cfg, B)
    chunked.seed(7)
    stepwise.draws.generators = [_StepDraws(7 + i) for i in range(B)]
    assert chunked.draws._chunked and not stepwise.draws._chunked
    rng = np.random.default_rng(1)
    for core in (chunked, stepwise):
        core.reset()
    early_resets = 0
    for _ in range(300):
        actions = rng.integers(0, 9, (B, cfg.n_uavs))
        results = [core.step(actions) for core in (chunked, stepwise)]
        assert all(np.array_equal(a, b) for a, b in zip(*results))
        for name in ARRAYS:
            assert np.array_equal(attrgetter(name)(chunked), attrgetter(name)(stepwise)), name
        early = rng.random(B) < 0.05
        early_resets += int(early.sum())
        ends = np.flatnonzero(results[0][1] | early)
        if ends.size:
            for core in (chunked, stepwise):
                core.reset(ends)
    assert early_resets > 10
    chunked.draws.rewind(np.arange(B))  # what a reset does first: then the generators stand in the same place
    for a, b in zip(chunked.draws.generators, stepwise.draws.generators):
        assert a.bit_generator.state == b.g.bit_generator.state


@pytest.mark.parametrize("kwargs", [{}, {"gcla": True}, {"obstacle_radius": 0}, {"obstacle_radius": 6, "grid_size": (9, 13)}])
def test_observations_match_the_state_they_are_kept_in_step_with(kwargs):
    # the core keeps float32 copies (the belief, a padded LSFV map) updated where they change; they must
    # equal what the state gives directly, step after step, through resets and GCLA ascents
    cfg = METSConfig(max_steps=12, **kwargs)
    core = METSCore(cfg, 3)
    core.seed(5)
    core.reset()
    rng = np.random.default_rng(2)
    C, r = core.n_cells, cfg.obstacle_radius
    offsets = [(dx, dy) for dx in range(-r, r + 1) for dy in range(-r, r + 1)]
    for _ in range(40):
        _, done = core.step(rng.integers(0, 9, (3, cfg.n_uavs)))
        if done.any():
            core.reset(np.flatnonzero(done))
        obs = core.observations()
        assert np.array_equal(
            obs[..., :C], np.broadcast_to(core.tepm.belief[:, None, :C].astype(np.float32), obs[..., :C].shape)
        )
        assert np.array_equal(core.agent_states()[:, :, 0].reshape(3, cfg.n_uavs, C), obs[..., :C])
        h = entropy(core.tepm.belief[:, :C])
        assert np.allclose(core.tepm.entropy[:, :C], h, rtol=0, atol=1e-15)
        lsfv = np.where(core.obstacles.known[:, :C], -1.0, h).astype(np.float32)
        for b in range(3):
            for u in range(cfg.n_uavs):
                x, y = core.uav_xy[b, u]
                expected = [
                    lsfv[b, (x + dx) * core.ny + y + dy] if 0 <= x + dx < core.nx and 0 <= y + dy < core.ny else -1.0
                    for dx, dy in offsets
                ]
                assert np.array_equal(obs[b, u, C : C + len(offsets)], np.float32(expected))
