"""Each equation and rule of docs/environment.md, "One step" against a hand computation, on crafted scenarios
with set draws."""

from __future__ import annotations

import math

import numpy as np
import pytest
from handmade import act, crafted, disc_index

from sb3_mets.envs.core import ESCAPING, STATIONARY, zone_matrix

STAY, UP, DOWN, LEFT, RIGHT = 8, 1, 4, 6, 7


def H(b: float) -> float:
    return 0.0 if b in (0.0, 1.0) else -(b * math.log2(b) + (1 - b) * math.log2(1 - b))


def bayes(b: float, z: bool, p: float = 0.9) -> float:
    ps = p if z else 1 - p
    return min(max(ps * b / (ps * b + (1 - ps) * (1 - b)), 0.01), 0.99)


# ---------------------------------------------------------------------------- Eq. 2, the clip, Eq. 8
def test_eq2_positive_and_negative_reports():
    env, draws = crafted(uavs=[(10, 10)], targets=[(11, 10)], sensor_noise=True)
    draws.push(
        {
            disc_index(env, 0, (11, 10), (10, 10)): 0.0,  # target cell: positive (0.0 < p)
            disc_index(env, 0, (10, 12), (10, 10)): 0.05,
        }
    )  # empty cell: a false positive (0.05 < 1 - p)
    act(env, STAY)
    b = env.belief_map
    assert b[11, 10] == pytest.approx(0.9)  # 0.9 * 0.5 / (0.9 * 0.5 + 0.1 * 0.5)
    assert b[10, 12] == pytest.approx(0.9)
    assert b[10, 10] == pytest.approx(0.1)  # negative report over an empty cell
    assert b[12, 10] == pytest.approx(0.1)
    assert b[13, 10] == pytest.approx(0.5)  # outside the disc of radius 2
    assert b[12, 11] == pytest.approx(0.5)  # (2, 1) is at distance sqrt(5) > 2
    assert np.isclose(b, 0.1).sum() == 13 - 2  # the 13-cell disc, two of them positive


def test_eq2_negative_report_over_a_target():
    env, _ = crafted(uavs=[(10, 10)], targets=[(11, 10)], sensor_noise=True)
    act(env, STAY)
    assert env.belief_map[11, 10] == pytest.approx(0.1)  # missed: 0.999 > p


def test_two_uavs_over_one_cell_give_two_updates():
    env, draws = crafted(uavs=[(10, 10), (10, 10)], targets=[(15, 15)], sensor_noise=True)
    cell = (11, 10)
    draws.push({disc_index(env, 0, cell, (10, 10)): 0.05, disc_index(env, 1, cell, (10, 10)): 0.05})
    act(env, STAY, STAY)
    assert env.belief_map[cell] == pytest.approx(bayes(bayes(0.5, True), True))  # 0.81 / 0.82
    assert env.belief_map[10, 10] == pytest.approx(bayes(bayes(0.5, False), False))


def test_belief_clip():
    env, draws = crafted(uavs=[(10, 10)], targets=[(15, 15)], sensor_noise=True)
    pos = disc_index(env, 0, (11, 10), (10, 10))
    expected_hi, expected_lo = 0.5, 0.5
    for _ in range(4):
        draws.push({pos: 0.0})
        act(env, STAY)
        expected_hi, expected_lo = bayes(expected_hi, True), bayes(expected_lo, False)
        assert env.belief_map[11, 10] == pytest.approx(expected_hi)
        assert env.belief_map[10, 10] == pytest.approx(expected_lo)
    assert env.belief_map[11, 10] == pytest.approx(0.99)
    assert env.belief_map[10, 10] == pytest.approx(0.01)
    assert env.belief_map.min() >= 0.01 and env.belief_map.max() <= 0.99


def test_eq8_entropy():
    from sb3_mets.envs.belief import entropy

    assert entropy(0.5) == pytest.approx(1.0)
    assert entropy(0.9) == pytest.approx(H(0.9))
    assert entropy(np.array([0.0, 1.0])) == pytest.approx([0.0, 0.0], abs=1e-12)
    assert entropy(0.01) == pytest.approx(entropy(0.99))


# ---------------------------------------------------------------------------- Eq. 13, Eq. 10
def test_eq13_eq10_information_reward():
    env, _ = crafted(uavs=[(10, 10)], targets=[(15, 15)])
    _, rewards, _, _, _ = act(env, STAY)
    j_e = 13 * (H(0.5) - H(0.1))
    assert rewards["uav_0"] == pytest.approx(0.2 * j_e)
    _, rewards, _, _, _ = act(env, STAY)  # the same cells again: 0.1 -> 0.0122
    assert rewards["uav_0"] == pytest.approx(0.2 * 13 * (H(0.1) - H(bayes(0.1, False))))


def test_eq10_weights_and_event_rewards():
    env, draws = crafted(
        uavs=[(10, 10), (10, 10)], targets=[(11, 10)], reward_weights=(2.0, 0.5, 3.0), r_first=7.0, escape_move_prob=0.0
    )
    cell = (11, 10)
    draws.push({disc_index(env, 0, cell, (10, 10)): 0.0, disc_index(env, 1, cell, (10, 10)): 0.0})
    _, rewards, _, _, _ = act(env, STAY, STAY)
    j_e = 12 * (H(0.5) - H(bayes(bayes(0.5, False), False))) + (H(0.5) - H(bayes(bayes(0.5, True), True)))
    assert rewards["uav_1"] == pytest.approx(2.0 * 7.0 + 0.5 * j_e)
    assert env.metrics()["first_searches"] == 1


# ---------------------------------------------------------------------------- Eq. 4 border clipping
@pytest.mark.parametrize(
    "start, move, end",
    [
        ((0, 0), 0, (0, 1)),
        ((0, 0), 3, (0, 0)),
        ((0, 0), 5, (1, 0)),
        ((19, 19), 2, (19, 19)),
        ((19, 19), 5, (19, 18)),
        ((5, 5), 0, (4, 6)),
        ((5, 5), 4, (5, 4)),
        ((5, 5), 8, (5, 5)),
    ],
)
def test_eq4_moves_clipped_at_border(start, move, end):
    env, _ = crafted(uavs=[start], targets=[(10, 10)])
    act(env, move)
    assert tuple(env.uav_cells[0]) == end


# ---------------------------------------------------------------------------- collisions, Eq. 14
def test_collisions_at_d_safe():
    env, _ = crafted(uavs=[(5, 7), (7, 7), (9, 9)], targets=[(15, 15)], obstacles=[(5, 5), (9, 8)])
    _, rewards, _, _, _ = act(env, DOWN, 3, STAY)  # (5,6): distance 1; (6,6): sqrt 2; (9,9): distance 1
    assert env.core.step_collisions[0].tolist() == [True, False, True]
    assert env.metrics()["collisions"] == 2
    j_e = env.core.step_info_gain[0]
    assert rewards["uav_0"] == pytest.approx(0.2 * j_e + 1.0 * -1.0 * 2)


def test_collision_radius_is_configurable_and_obstacle_cell_collides():
    env, _ = crafted(uavs=[(7, 7), (3, 3)], targets=[(15, 15)], obstacles=[(5, 5), (3, 3)], d_safe=1.5)
    act(env, 3, STAY)  # (6, 6) at sqrt 2 <= 1.5; (3, 3) on the obstacle itself
    assert env.core.step_collisions[0].tolist() == [True, True]


def test_unknown_obstacles_collide_too():
    env, _ = crafted(uavs=[(0, 0)], targets=[(15, 15)], obstacles=[(18, 18)])
    assert not env.known_obstacles[18, 18]
    env.core.place(0, uavs=[(18, 19)])
    env.core.obstacles.known[0, :400] = False  # pretend nobody saw it
    act(env, STAY)
    assert env.core.step_collisions[0, 0]


# ---------------------------------------------------------------------------- the escape machine
def test_alert_radius():
    env, _ = crafted(uavs=[(12, 10), (0, 0)], targets=[(10, 10), (5, 15)])
    env.core.place(0, uavs=[(12, 10), (7, 16)])  # (7,16)-(5,15): sqrt 5 > 2
    act(env, STAY, STAY)
    assert env.target_states.tolist() == [ESCAPING, STATIONARY]


def test_escape_moves_n_c_cells_then_stops_and_never_again():
    env, draws = crafted(uavs=[(12, 10)], targets=[(10, 10)], escape_move_prob=1.0)
    draws.push({env.core.disc_size + 1: 0.0})  # direction draw 0 -> left-up (-1, +1)
    act(env, STAY)
    path = [tuple(env.target_cells[0])]
    states = [int(env.target_states[0])]
    for _ in range(4):
        act(env, STAY)
        path.append(tuple(env.target_cells[0]))
        states.append(int(env.target_states[0]))
    assert path == [(9, 11), (8, 12), (7, 13), (6, 14), (6, 14)]
    assert states == [ESCAPING, ESCAPING, ESCAPING, STATIONARY, STATIONARY]
    assert env.core.targets.attempts_left[0, 0] == 0
    env.core.place(0, uavs=[(6, 12)])  # next to it again: no second escape
    act(env, STAY)
    assert env.target_states[0] == STATIONARY and tuple(env.target_cells[0]) == (6, 14)


def test_escape_with_pc_zero_stays_put_for_the_period():
    env, _ = crafted(uavs=[(12, 10)], targets=[(10, 10)], escape_move_prob=0.0)
    states = []
    for _ in range(5):
        act(env, STAY)
        states.append(int(env.target_states[0]))
        assert tuple(env.target_cells[0]) == (10, 10)
    assert states == [ESCAPING] * 3 + [STATIONARY] * 2  # the period counts the alert step, as when it flees


@pytest.mark.parametrize(
    "target, blocker",
    [((0, 10), None), ((10, 10), "obstacle"), ((10, 10), "target")],
)
def test_blocked_escape_ends_early(target, blocker):
    obstacles = [(9, 10)] if blocker == "obstacle" else []
    targets = [target] + ([(9, 10)] if blocker == "target" else [(15, 15)])
    env, draws = crafted(uavs=[(target[0] + 2, target[1])], targets=targets, obstacles=obstacles, escape_move_prob=1.0)
    T = 2
    draws.push({env.core.disc_size + T + 0: 6 / 8 + 0.01})  # target 0's direction: 6 = left (-1, 0)
    act(env, STAY)
    assert tuple(env.target_cells[0]) == target
    assert env.target_states[0] == STATIONARY
    assert env.core.targets.attempts_left[0, 0] == 0


def test_concealment_while_escaping():
    env, draws = crafted(uavs=[(12, 10)], targets=[(10, 10), (14, 10)], escape_move_prob=0.0, escape_attempts=0)
    env.core.targets.state[0, 0] = ESCAPING  # target 0 conceals for a while; target 1 is stationary
    env.core.targets.escape_left[0, 0] = 3
    env.core.targets.refresh_reports(np.array([0]))
    draws.push({disc_index(env, 0, (10, 10), (12, 10)): 0.6, disc_index(env, 0, (14, 10), (12, 10)): 0.6})
    act(env, STAY)
    assert env.belief_map[10, 10] == pytest.approx(0.1)  # 0.6 >= escape_detect_prob 0.5: the escaping one is missed
    assert env.belief_map[14, 10] == pytest.approx(0.9)  # the stationary one is seen (truthful scans)


# ---------------------------------------------------------------------------- events
def _first_search(env, draws, cell, at):
    draws.push(
        {
            disc_index(env, 0, cell, at): 0.0,
            disc_index(env, 1, cell, at): 0.0,
            env.core.disc_size * 2 + env.core.n_targets: 7 / 8 + 0.01,
        }
    )  # flee right
    return act(env, STAY, STAY)


def test_first_search_then_search_again_once_per_escape():
    env, draws = crafted(uavs=[(10, 10), (10, 10)], targets=[(11, 10)], escape_move_prob=1.0)
    _, rewards, _, _, _ = _first_search(env, draws, (11, 10), (10, 10))
    assert env.metrics()["first_searches"] == 1 and env.targets_found[0]
    assert env.core.step_first[0] == 1
    for _ in range(3):
        act(env, STAY, STAY)
    assert tuple(env.target_cells[0]) == (15, 10) and env.target_states[0] == STATIONARY
    assert env.metrics()["searches_again"] == 0
    env.core.place(0, uavs=[(14, 10), (14, 10)])
    draws.push({disc_index(env, 0, (15, 10), (14, 10)): 0.0, disc_index(env, 1, (15, 10), (14, 10)): 0.0})
    before = env.core.total_entropy[0]
    _, rewards, _, _, _ = act(env, STAY, STAY)
    j_e = before - env.core.total_entropy[0]
    assert env.metrics()["searches_again"] == 1 and env.metrics()["first_searches"] == 1
    assert rewards["uav_0"] == pytest.approx(1.0 * 5.0 + 0.2 * j_e)  # r_t2 = 5
    draws.push({disc_index(env, 0, (15, 10), (14, 10)): 0.0, disc_index(env, 1, (15, 10), (14, 10)): 0.0})
    act(env, STAY, STAY)  # seen again without having moved again: no new event
    m = env.metrics()
    assert m["searches_again"] == 1 and m["repeat_ratio"] == pytest.approx(1.0)


def test_a_target_in_a_cell_seen_empty_needs_two_looks():
    env, _ = crafted(uavs=[(10, 10)], targets=[(15, 15)], escape_attempts=0)  # it never flees
    act(env, STAY)  # (11, 10) seen empty: b = 0.1
    env.core.place(0, targets=[(11, 10)])  # a target stands there now
    act(env, STAY)  # one look: 0.1 -> 0.5, not above epsilon = 0.85
    assert env.belief_map[11, 10] == pytest.approx(0.5) and env.metrics()["first_searches"] == 0
    act(env, STAY)  # a second: 0.5 -> 0.9
    assert env.metrics()["first_searches"] == 1


def test_false_alarm_counted_once_and_not_rewarded():
    env, draws = crafted(uavs=[(10, 10), (10, 10)], targets=[(15, 15)], sensor_noise=True)
    cell = (11, 10)
    draws.push({disc_index(env, 0, cell, (10, 10)): 0.05, disc_index(env, 1, cell, (10, 10)): 0.05})
    _, rewards, _, _, _ = act(env, STAY, STAY)
    assert env.metrics()["false_alarms"] == 1 and env.metrics()["first_searches"] == 0
    assert rewards["uav_0"] == pytest.approx(0.2 * env.core.step_info_gain[0])
    draws.push({disc_index(env, 0, cell, (10, 10)): 0.05})
    act(env, STAY, STAY)  # still above epsilon: no new rise
    assert env.metrics()["false_alarms"] == 1


# ---------------------------------------------------------------------------- GCLA
def test_gcla_zones_in_observation():
    env, _ = crafted(uavs=[(3, 3), (16, 16)], targets=[(10, 10)], gcla=True)
    for moves in [(RIGHT, LEFT), (UP, DOWN), (2, 3)]:
        obs, *_ = act(env, *moves)
    h = env.core.tepm.entropy[0, :400].reshape(20, 20)
    xs, ys = np.array_split(np.arange(20), 3), np.array_split(np.arange(20), 3)
    # action order: 0 left-up, 1 up, 2 right-up, 3 left-down, 4 down, 5 right-down, 6 left, 7 right, 8 stay
    zone_of_action = [(0, 2), (1, 2), (2, 2), (0, 0), (1, 0), (2, 0), (0, 1), (2, 1), (1, 1)]
    expected = [h[np.ix_(xs[i], ys[j])].mean() for i, j in zone_of_action]
    start = 400 + 81
    assert obs["uav_0"][start : start + 9] == pytest.approx(expected, rel=1e-5)
    assert obs["uav_1"][start : start + 9] == pytest.approx(expected, rel=1e-5)
    assert zone_matrix(20, 20).sum(axis=0) == pytest.approx(np.ones(9))


def test_gcla_local_ascent_eq15():
    env, draws = crafted(uavs=[(10, 10), (10, 10)], targets=[(11, 10)], gcla=True, escape_move_prob=0.0)
    draws.push({disc_index(env, 0, (11, 10), (10, 10)): 0.0, disc_index(env, 1, (11, 10), (10, 10)): 0.0})
    act(env, STAY, STAY)  # first search of target 0 at (11, 10), step 1
    assert env.metrics()["first_searches"] == 1
    env.core.place(0, uavs=[(0, 19), (0, 19)])  # far from the ascent area, x in 7..15, y in 6..14
    area = (slice(7, 16), slice(6, 15))
    for k in range(1, 12):
        before = env.belief_map.copy()
        _, rewards, _, _, _ = act(env, STAY, STAY)
        after = env.belief_map
        if k <= 10:  # b relaxes towards p_max = 0.5
            expected = np.clip(0.5 + (before[area] - 0.5) * math.exp(-0.5 * k), 0.01, 0.99)
            assert after[area] == pytest.approx(expected)
        else:  # ascent_steps = 10: over
            assert after[area] == pytest.approx(before[area])
        outside = np.ones((20, 20), bool)
        outside[area] = False
        outside[0:3, 17:20] = False  # the UAVs' own footprint
        assert after[outside] == pytest.approx(before[outside])
        # J_E of Eq. 13 counts every change of b: the ascent's rise of entropy as a cost, the scans' fall a gain
        j_e = sum(H(b) for b in before.ravel()) - sum(H(b) for b in after.ravel())
        assert rewards["uav_0"] == pytest.approx(0.2 * j_e)
        if k == 1:
            assert j_e < 6 * (H(0.5) - H(bayes(bayes(0.5, False), False)))  # less than the corner scans' gain


def test_gcla_off_means_no_ascent():
    env, draws = crafted(uavs=[(10, 10), (10, 10)], targets=[(11, 10)], gcla=False, escape_move_prob=0.0)
    draws.push({disc_index(env, 0, (11, 10), (10, 10)): 0.0, disc_index(env, 1, (11, 10), (10, 10)): 0.0})
    act(env, STAY, STAY)
    env.core.place(0, uavs=[(0, 19), (0, 19)])
    before = env.belief_map.copy()
    act(env, STAY, STAY)
    assert env.belief_map[7:16, 6:15] == pytest.approx(before[7:16, 6:15])


# ---------------------------------------------------------------------------- observation layout
def test_observation_layout_default():
    env, _ = crafted(uavs=[(0, 0), (19, 19), (5, 10)], targets=[(10, 10)], obstacles=[(2, 2)])
    obs = env._observe()
    assert obs["uav_0"].shape == (487,) and obs["uav_0"].dtype == np.float32
    o = obs["uav_0"]
    assert o[:400] == pytest.approx(env.belief_map.ravel())
    lsfv = o[400:481].reshape(9, 9)  # dx-major, offsets -4..4
    assert (lsfv[:4, :] == -1).all() and (lsfv[:, :4] == -1).all()  # off the map (x < 0 or y < 0)
    assert lsfv[4 + 2, 4 + 2] == -1  # the known obstacle at (2, 2)
    assert lsfv[4 + 1, 4 + 1] == pytest.approx(1.0)  # H(0.5)
    assert o[481:483] == pytest.approx([0.0, 0.0])
    assert o[483:487] == pytest.approx([1.0, 1.0, 5 / 19, 10 / 19])
    assert obs["uav_1"][481:487] == pytest.approx([1.0, 1.0, 0.0, 0.0, 5 / 19, 10 / 19])


def test_observation_sizes():
    from sb3_mets.envs import mets_v1

    assert mets_v1.parallel_env().observation_space("uav_0").shape == (487,)
    assert mets_v1.parallel_env(gcla=True).observation_space("uav_0").shape == (496,)
    assert mets_v1.parallel_env(n_uavs=5, grid_size=(30, 10)).observation_space("uav_0").shape == (300 + 81 + 10,)


def test_dict_observation_state_image():
    env, _ = crafted(uavs=[(0, 0), (4, 5), (4, 5)], targets=[(10, 10)], obstacles=[(2, 2)], obs_type="dict")
    obs, *_ = act(env, STAY, STAY, RIGHT)
    s0, s2 = obs["uav_0"]["state"], obs["uav_2"]["state"]
    assert s0.shape == (7, 20, 20) and s0.dtype == np.float32
    assert s0[0] == pytest.approx(env.belief_map)
    assert s0[2][2, 2] == 1.0 and s0[2].sum() == env.known_obstacles.sum()
    assert s0[3].sum() == 1 and s0[3][0, 0] == 1  # this UAV
    assert s0[4][4, 5] == 1 and s0[4][5, 5] == 1 and s0[4].sum() == 2  # the others
    assert s2[3][5, 5] == 1 and s2[4][0, 0] == 1 and s2[4][4, 5] == 1
    assert s0[5] == pytest.approx(env.scanned_mask.astype(float))
    assert s0[6] == pytest.approx(np.full((20, 20), 1 - 1 / 50))
    assert obs["uav_0"]["obs"].shape == (487,)
    assert env.state().shape == (6, 20, 20)
    assert env.state()[3].sum() == 3  # the UAVs' cells


def test_reset_scans_nothing_and_knows_base_window():
    from sb3_mets.envs import mets_v1

    env = mets_v1.parallel_env()
    obs, _ = env.reset(seed=4)
    assert (env.belief_map == 0.5).all() and not env.scanned_mask.any()
    assert obs["uav_0"][:400] == pytest.approx(0.5)
    window = np.zeros((20, 20), bool)
    window[:5, :5] = True
    assert (env.known_obstacles == (env.true_obstacles & window)).all()
    assert (env.uav_cells == 0).all()
    # targets and obstacles on distinct free cells outside the base's 3x3 neighbourhood
    tc = [tuple(c) for c in env.target_cells]
    assert len(set(tc)) == 10 and env.true_obstacles.sum() == 15
    assert all(max(x, y) > 1 and not env.true_obstacles[x, y] for x, y in tc)
    assert not env.true_obstacles[:2, :2].any()


def test_agent_id_option_appends_one_hot():
    from sb3_mets.envs import mets_v1

    env = mets_v1.parallel_env(agent_id=True)
    obs, _ = env.reset(seed=0)
    assert env.observation_space("uav_0").shape == (490,)
    assert obs["uav_0"][-3:].tolist() == [1, 0, 0] and obs["uav_2"][-3:].tolist() == [0, 0, 1]
    # all at the base: without the id the three observations are identical, so a deterministic shared
    # policy could not split the team
    assert np.array_equal(obs["uav_0"][:487], obs["uav_1"][:487])
