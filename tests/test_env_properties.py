"""Property-based tests: random valid configs and action sequences keep the env's invariants."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sb3_mets.envs import METSConfig, mets_v1


@st.composite
def configs(draw):
    nx, ny = draw(st.integers(3, 12)), draw(st.integers(3, 12))
    base = (draw(st.integers(0, nx - 1)), draw(st.integers(0, ny - 1)))
    free = nx * ny - (min(base[0] + 1, nx - 1) - max(base[0] - 1, 0) + 1) * (
        min(base[1] + 1, ny - 1) - max(base[1] - 1, 0) + 1
    )
    n_targets = draw(st.integers(0, free))
    n_obstacles = draw(st.integers(0, free - n_targets))
    lo = draw(st.floats(0.0, 0.4))
    hi = draw(st.floats(0.6, 1.0))
    prob = st.floats(0.0, 1.0)
    return METSConfig(
        grid_size=(nx, ny),
        base=base,
        n_uavs=draw(st.integers(1, 4)),
        n_targets=n_targets,
        n_obstacles=n_obstacles,
        max_steps=draw(st.integers(1, 25)),
        detect_radius=draw(st.floats(0.0, 3.0)),
        obstacle_radius=draw(st.integers(0, 4)),
        target_alert_radius=draw(st.floats(0.0, 3.0)),
        escape_cells=draw(st.integers(0, 5)),
        escape_attempts=draw(st.integers(0, 3)),
        escape_move_prob=draw(prob),
        escape_detect_prob=draw(prob),
        sensor_p=draw(prob),
        prior=draw(st.floats(lo, hi)),
        p_max=draw(prob),
        belief_clip=(lo, hi),
        confirm_threshold=draw(prob),
        d_safe=draw(st.floats(0.0, 2.5)),
        gcla=draw(st.booleans()),
        ascent_rate=draw(st.floats(0.0, 2.0)),
        ascent_steps=draw(st.integers(0, 12)),
        obs_type=draw(st.sampled_from(["flat", "dict"])),
    )


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cfg=configs(), seed=st.integers(0, 2**31), episodes=st.integers(1, 3))
def test_invariants_hold(cfg, seed, episodes):
    env = mets_v1.parallel_env(config=cfg)
    rng = np.random.default_rng(seed)
    lo, hi = cfg.belief_clip
    space = env.observation_space("uav_0")
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        total_reward, moves_seen = 0.0, 0
        prev_targets = env.target_cells.copy()
        while env.agents:
            obs, rew, term, trunc, infos = env.step(dict(zip(env.agents, rng.integers(0, 9, cfg.n_uavs))))
            total_reward += rew["uav_0"]
            b = env.belief_map
            assert (b >= lo - 1e-12).all() and (b <= hi + 1e-12).all()
            u = env.uav_cells
            assert (u >= 0).all() and (u[:, 0] < cfg.grid_size[0]).all() and (u[:, 1] < cfg.grid_size[1]).all()
            t = env.target_cells
            moves_seen += int((t != prev_targets).any(axis=1).sum())
            prev_targets = t.copy()
            assert len({tuple(c) for c in t}) == cfg.n_targets  # distinct
            assert not env.true_obstacles[t[:, 0], t[:, 1]].any()  # never on an obstacle
            assert (env.known_obstacles <= env.true_obstacles).all()
            assert all(space.contains(o) for o in obs.values())
            m = env.metrics()
            assert 0.0 <= m["coverage_rate"] <= 1.0
            assert m["coverage_rate"] == np.float64(env.scanned_mask.mean())
            assert m["first_searches"] == int(env.targets_found.sum()) <= cfg.n_targets
            assert m["searches_again"] <= moves_seen
            assert m["collisions"] <= cfg.n_uavs * env.step_count
            assert (env.core.targets.attempts_left >= 0).all()
        info = infos["uav_0"]
        assert info["length"] == cfg.max_steps
        assert np.isclose(info["episode_reward"], total_reward)
        expected_ratio = info["searches_again"] / info["first_searches"] if info["first_searches"] else 0.0
        assert np.isclose(info["repeat_ratio"], expected_ratio)
