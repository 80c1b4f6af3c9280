"""METS-v1's rules (docs/environment.md, "Readings of the paper"), equation by equation, on hand-placed layouts
with set draws (see handmade.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from handmade import act, crafted, disc_index

from sb3_mets.envs import METSConfig, mets_v1
from sb3_mets.envs.belief import entropy
from sb3_mets.envs.layout import ObservationLayout, StateLayout
from sb3_mets.envs.targets import ESCAPING, STATIONARY

STAY, UP, RIGHT = 8, 1, 7


def bayes(b: float, z: bool, p: float = 0.9) -> float:
    ps = p if z else 1 - p
    return min(max(ps * b / (ps * b + (1 - ps) * (1 - b)), 0.01), 0.99)


def flee(env, j: int, direction: int) -> dict[int, float]:
    """Draws that make target ``j`` flee along move ``direction`` when it is alerted this step."""
    base = env.core.n_uavs * env.core.disc_size
    return {base + j: 0.0, base + env.core.n_targets + j: direction / 8 + 0.01}


# ---------------------------------------------------------------------------- Eq. 2 with truthful scans
def test_truthful_scan_posteriors_of_an_empty_cell_and_a_stationary_target():
    env, draws = crafted(uavs=[(10, 10)], targets=[(11, 10)], escape_move_prob=0.0)
    draws.push({disc_index(env, 0, (11, 10), (10, 10)): 0.999, disc_index(env, 0, (10, 12), (10, 10)): 0.0})
    act(env, STAY)  # the draws do not matter: the payload reports the truth
    b = env.belief_map
    assert b[11, 10] == pytest.approx(0.9)  # 0.9 · 0.5 / (0.9 · 0.5 + 0.1 · 0.5)
    assert b[10, 12] == pytest.approx(0.1)
    assert b[10, 10] == pytest.approx(0.1)
    assert b[12, 11] == pytest.approx(0.5)  # (2, 1) lies at sqrt(5) > n_u: not scanned
    assert np.isclose(b, 0.1).sum() == 12 and np.isclose(b, 0.9).sum() == 1  # the 13-cell disc


def test_two_uavs_over_one_cell_give_two_truthful_updates():
    env, _ = crafted(uavs=[(10, 10), (10, 10)], targets=[(11, 10)], escape_move_prob=0.0)
    act(env, STAY, STAY)
    assert env.belief_map[11, 10] == pytest.approx(bayes(bayes(0.5, True), True))  # 0.9878
    assert env.belief_map[10, 10] == pytest.approx(bayes(bayes(0.5, False), False))  # 0.0122


def test_an_escaping_target_reports_with_escape_detect_prob():
    env, draws = crafted(uavs=[(10, 10)], targets=[(11, 10), (5, 5)], escape_detect_prob=0.5)
    core = env.core
    core.targets.state[0, 0] = ESCAPING
    core.targets.escape_left[0, 0] = 3
    core.targets.refresh_reports(np.array([0]))
    assert core.targets.report_prob[0, 11 * 20 + 10] == 0.5
    draws.push({disc_index(env, 0, (11, 10), (10, 10)): 0.49})  # below 0.5: "target"
    act(env, STAY)
    assert env.belief_map[11, 10] == pytest.approx(0.9)
    env, draws = crafted(uavs=[(10, 10)], targets=[(11, 10), (5, 5)], escape_detect_prob=0.5)
    env.core.targets.state[0, 0] = ESCAPING
    env.core.targets.escape_left[0, 0] = 3
    env.core.targets.refresh_reports(np.array([0]))
    draws.push({disc_index(env, 0, (11, 10), (10, 10)): 0.51})  # its false information: "no target"
    act(env, STAY)
    assert env.belief_map[11, 10] == pytest.approx(0.1)


def test_sensor_noise_gives_misses_and_false_detections():
    env, draws = crafted(uavs=[(10, 10)], targets=[(11, 10)], escape_move_prob=0.0, sensor_noise=True)
    draws.push({disc_index(env, 0, (11, 10), (10, 10)): 0.95, disc_index(env, 0, (10, 12), (10, 10)): 0.05})
    act(env, STAY)
    assert env.belief_map[11, 10] == pytest.approx(0.1)  # a miss: 0.95 > p
    assert env.belief_map[10, 12] == pytest.approx(0.9)  # a false detection: 0.05 < 1 - p
    assert env.metrics()["false_alarms"] == 1
    noisy = [_episode_metrics(seed, sensor_noise=True) for seed in range(3)]
    truthful = [_episode_metrics(seed) for seed in range(3)]
    assert sum(m["false_alarms"] for m in noisy) > 0
    assert all(m["false_alarms"] == 0 for m in truthful)  # truthful scans raise b above ε only over a target


# ---------------------------------------------------------------------------- Eq. 11: first search, search again
def test_a_stationary_target_is_first_searched_at_the_look_that_alerts_it():
    env, draws = crafted(uavs=[(8, 10)], targets=[(12, 10)], r_first=5.0)
    draws.push(flee(env, 0, RIGHT))
    _, rewards, *_ = act(env, RIGHT)  # to (9, 10): the target (12, 10) is 3 cells away, out of both discs
    assert env.metrics()["first_searches"] == 0 and env.target_states[0] == STATIONARY
    draws.push(flee(env, 0, RIGHT))
    _, rewards, *_ = act(env, RIGHT)  # to (10, 10): distance 2, scanned and alerted in the same step
    assert env.belief_map[12, 10] == pytest.approx(0.9) and 0.9 > env.config.confirm_threshold
    assert env.metrics()["first_searches"] == 1 and env.metrics()["first_before_escape"] == 1
    assert env.target_states[0] == ESCAPING and tuple(env.target_cells[0]) == (13, 10)  # found, then fled
    assert rewards["uav_0"] == pytest.approx(5.0 + 0.2 * env.core.step_info_gain[0])


def test_a_target_is_searched_again_once_per_escape():
    # escape_detect_prob 1: a fleeing target reports at every look, so it is seen above ε at each new cell
    env, draws = crafted(uavs=[(10, 10)], targets=[(12, 10)], escape_detect_prob=1.0, escape_cells=8)
    draws.push(flee(env, 0, RIGHT))
    act(env, STAY)  # first search at (12, 10); it flees right, to (13, 10)
    assert env.metrics()["first_searches"] == 1 and tuple(env.target_cells[0]) == (13, 10)
    again = []
    for _ in range(5):  # the UAV follows two cells behind: every look sees the target above ε at a new cell
        act(env, RIGHT)
        x = int(env.target_cells[0][0])
        assert env.belief_map[x - 1, 10] > env.config.confirm_threshold  # where the scan saw it, before its move
        again.append(env.metrics()["searches_again"])
    assert again == [1, 1, 1, 1, 1]  # one escape, one search again
    assert env.metrics()["escapes"] == 1


def test_a_target_is_searched_again_after_it_stops():
    env, draws = crafted(uavs=[(10, 10)], targets=[(12, 10)], escape_detect_prob=0.0, r_again=5.0)
    draws.push(flee(env, 0, RIGHT))
    act(env, STAY)  # found at (12, 10); flees right for n_c = 4 steps: (13, 10) now, then 14, 15, 16
    for _ in range(3):
        act(env, STAY)
    assert tuple(env.target_cells[0]) == (16, 10) and env.target_states[0] == STATIONARY
    assert env.metrics()["searches_again"] == 0
    act(env, RIGHT)
    act(env, RIGHT)  # (12, 10): (16, 10) is 4 away
    _, rewards, *_ = act(env, RIGHT)  # (13, 10): (16, 10) is 3 away
    assert env.metrics()["searches_again"] == 0
    _, rewards, *_ = act(env, RIGHT)  # (14, 10): one look at the unscanned (16, 10) confirms it again
    assert env.metrics()["searches_again"] == 1
    assert rewards["uav_0"] == pytest.approx(5.0 + 0.2 * env.core.step_info_gain[0])
    for _ in range(3):
        act(env, STAY)
    assert env.metrics()["searches_again"] == 1  # no escape attempt left: no second search again


def test_searches_again_never_exceed_escapes():
    episodes = [_episode_metrics(seed, gcla=bool(seed % 2), max_steps=80) for seed in range(6)]
    for m in episodes:
        assert m["searches_again"] <= m["escapes"] <= 10
        assert m["first_before_escape"] <= m["first_searches"]
    assert sum(m["escapes"] for m in episodes) > 0  # the bound is tested on episodes where targets escape
    assert sum(m["searches_again"] for m in episodes) > 0


# ---------------------------------------------------------------------------- Eq. 15: the local ascent
def test_the_ascent_moves_every_cell_of_its_area_towards_p_max():
    env, draws = crafted(uavs=[(10, 10)], targets=[(12, 10)], gcla=True, escape_move_prob=0.0, ascent_rate=0.5)
    act(env, STAY)  # first search at (12, 10), step 1
    before = env.belief_map.copy()
    act(env, 0)  # the UAV leaves to (9, 11): step 2, k = 1 for the ascent
    after = env.belief_map
    scanned_now = {(9 + dx, 11 + dy) for dx in range(-2, 3) for dy in range(-2, 3) if dx * dx + dy * dy <= 4}
    factor = math.exp(-0.5 * 1)
    moved = 0
    for x in range(12 - 4, 12 + 5):
        for y in range(10 - 4, 10 + 5):
            if (x, y) in scanned_now:
                continue
            expected = 0.5 + (before[x, y] - 0.5) * factor
            assert after[x, y] == pytest.approx(min(max(expected, 0.01), 0.99))
            assert abs(after[x, y] - 0.5) <= abs(before[x, y] - 0.5) + 1e-12
            moved += before[x, y] != 0.5
    assert moved > 0
    outside = np.ones((20, 20), dtype=bool)
    outside[8:17, 6:15] = False
    for x, y in scanned_now:
        outside[x, y] = False
    assert np.array_equal(after[outside], before[outside])  # nothing else changes


def test_the_ascent_relaxation_stays_in_range():
    rng = np.random.default_rng(0)
    cfg = METSConfig(gcla=True, belief_clip=(0.0, 1.0), p_max=0.5)
    env = mets_v1.parallel_env(config=cfg)
    env.reset(seed=0)
    tepm = env.core.tepm
    for _ in range(50):
        tepm.belief[0, :400] = rng.random(400)
        before = tepm.belief[0, :400].copy()
        factor = rng.random(1)
        tepm.relax(np.array([0]), np.arange(400)[None, :], factor, env.core.obstacles.known)
        after = tepm.belief[0, :400]
        assert ((after >= 0) & (after <= 1)).all()
        lo, hi = np.minimum(before, 0.5), np.maximum(before, 0.5)
        assert ((after >= lo - 1e-12) & (after <= hi + 1e-12)).all()  # between b and p_max
        assert np.allclose(tepm.entropy[0, :400], entropy(after))  # the derived maps follow
        assert np.allclose(env.core.observations()[0, 0, :400], after.astype(np.float32))


def test_the_ascent_is_a_cost_in_j_e():
    env, _ = crafted(uavs=[(10, 10)], targets=[(12, 10)], gcla=True, escape_move_prob=0.0)
    plain, _ = crafted(uavs=[(10, 10)], targets=[(12, 10)], gcla=False, escape_move_prob=0.0)
    for e in (env, plain):
        act(e, STAY)
        act(e, STAY)  # the same scans; with GCLA the ascent raised the entropy first
    assert env.core.step_info_gain[0] < plain.core.step_info_gain[0]


# ---------------------------------------------------------------------------- Eq. 10 / Eq. 13 over an episode
@pytest.mark.parametrize("gcla", [False, True])
def test_episode_rewards_add_up_to_eq10_with_the_entropy_drop(gcla):
    cfg = METSConfig(gcla=gcla, max_steps=60)
    env = mets_v1.parallel_env(config=cfg)
    rng = np.random.default_rng(3)
    for seed in range(3):
        env.reset(seed=seed)
        h_start = entropy(env.belief_map).sum()
        total = 0.0
        while env.agents:
            _, rewards, _, _, infos = env.step({a: int(rng.integers(9)) for a in env.agents})
            total += rewards["uav_0"]
        h_end = entropy(env.belief_map).sum()
        m = infos["uav_0"]
        w1, w2, w3 = cfg.reward_weights
        expected = w1 * (cfg.r_first * m["first_searches"] + cfg.r_again * m["searches_again"])
        expected += w2 * (h_start - h_end) + w3 * cfg.r_collision * m["collisions"]
        assert total == pytest.approx(expected, rel=1e-9, abs=1e-9)
        assert m["episode_reward"] == pytest.approx(total)


# ---------------------------------------------------------------------------- layouts
def test_the_layouts_name_what_the_env_writes():
    cfg = METSConfig(gcla=True, agent_id=True, obs_type="dict")
    env = mets_v1.parallel_env(config=cfg)
    obs, _ = env.reset(seed=4)
    for _ in range(5):
        obs, *_ = env.step({a: 4 for a in env.agents})
    layout, planes = ObservationLayout.of(cfg), StateLayout.of(cfg)
    o, s = obs["uav_1"]["obs"], obs["uav_1"]["state"]
    assert layout.size == cfg.obs_size == len(o)
    assert np.array_equal(o[layout["belief"]], env.belief_map.ravel().astype(np.float32))
    assert np.array_equal(o[layout["agent_id"]], [0, 1, 0])
    assert np.array_equal(s[planes.index("known_obstacles")], env.known_obstacles)
    assert np.array_equal(s[planes.index("belief")], env.belief_map.astype(np.float32))
    x, y = env.uav_cells[1]
    assert s[planes.index("this_uav"), x, y] == 1 and s[planes.index("this_uav")].sum() == 1
    team = StateLayout.of(cfg, team=True)
    assert env.state().shape[0] == team.n_planes and env.state()[team.index("uavs"), x, y] == 1
    with pytest.raises(KeyError, match="its parts"):
        layout["nothing"]


def _episode_metrics(seed: int, **config) -> dict:
    env = mets_v1.parallel_env(**config)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    while env.agents:
        _, _, _, _, infos = env.step({a: int(rng.integers(9)) for a in env.agents})
    return infos["uav_0"]
