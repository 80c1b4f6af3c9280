"""The escape cue of the ego observation, ``ego_escape_cue`` (docs/environment.md, "The escape cue")."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from handmade import act, crafted, disc_index
from pettingzoo.test import parallel_api_test

from sb3_mets.envs import METSConfig, mets_v1
from sb3_mets.envs.ego import EgoLayout
from sb3_mets.envs.escape_cue import CUE_STEPS

STAY, RIGHT = 8, 7


def _cue_env(**kwargs):
    env, draws = crafted(
        uavs=[(10, 10), (10, 10)],
        targets=[(11, 10)],
        escape_move_prob=1.0,
        obs_type="ego",
        ego_escape_cue=True,
        **kwargs,
    )
    first = {disc_index(env, u, (11, 10), (10, 10)): 0.0 for u in (0, 1)}
    draws.push(first | {env.core.disc_size * 2 + 1: 7 / 8 + 0.01})  # found at (11, 10); it flees right
    act(env, STAY, STAY)
    return env, draws


def _candidates(env):
    return env.core.escape_cue.candidates(env.core.t)[0, : env.core.n_cells].reshape(env.core.nx, env.core.ny)


def test_a_vanished_target_makes_its_rays_candidates_until_they_are_scanned_after_it_stops():
    env, draws = _cue_env()
    assert not _candidates(env).any()  # found, not vanished
    act(env, STAY, STAY)  # (11, 10) scanned empty twice: b 0.988 -> 0.5, a vanish at step 2
    assert env.core.escape_cue.vanished_at[0, 11 * 20 + 10] == 2
    cand = _candidates(env)
    rays = {(11 + k * dx, 10 + k * dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1) if dx or dy for k in range(1, 5)}
    assert {tuple(c) for c in np.argwhere(cand)} == rays
    act(env, STAY, STAY)
    act(env, STAY, STAY)  # step 4: the target stops at (15, 10)
    assert tuple(env.target_cells[0]) == (15, 10) and _candidates(env)[15, 10]
    env.core.place(0, uavs=[(14, 10), (14, 10)])
    act(env, STAY, STAY)  # step 5 looks from (14, 10): the rays' cells within its disc are no longer candidates
    cand = _candidates(env)
    assert not cand[15, 10] and not cand[13, 10] and not cand[12, 10]
    assert cand[11, 14] and cand[7, 6]  # the far rays stay
    for _ in range(CUE_STEPS * 4 - 3):
        act(env, STAY, STAY)
    assert env.core.t[0] == 2 + CUE_STEPS * 4 and _candidates(env).any()
    act(env, STAY, STAY)
    assert not _candidates(env).any()  # followed for CUE_STEPS x escape_cells steps after the vanish


@pytest.mark.parametrize("follow", [1, 0])
def test_escape_cue_follow_sets_how_long_a_vanish_is_followed(follow):
    """``escape_cue_follow`` k: the rays stay candidates for k x escape_cells steps after the vanish; 0: to the
    episode's end, while they are not scanned."""
    env, _ = _cue_env(escape_cue_follow=follow)
    act(env, STAY, STAY)  # the vanish at step 2
    assert _candidates(env)[7, 6]
    for _ in range(4):  # escape_cells 4: steps 3..6
        act(env, STAY, STAY)
    assert env.core.t[0] == 2 + 4 and _candidates(env)[7, 6]
    for _ in range(30):
        act(env, STAY, STAY)
    assert _candidates(env)[7, 6] == (follow == 0)


def test_each_move_sees_the_candidates_in_its_footprint_and_the_distance_to_the_nearest():
    env, _ = _cue_env()
    act(env, STAY, STAY)
    core = env.core
    cue = core.escape_cue.features(core.t, core.uav_cell)[0, 0]  # UAV 0 at (10, 10)
    share, distance = cue[:9], cue[9:]
    disc = core.geometry.scan_disc[core.geometry.move[10 * 20 + 10, RIGHT]]
    assert share[RIGHT] == pytest.approx(_candidates(env).reshape(-1)[disc[disc < core.n_cells]].sum() / len(disc))
    assert share[RIGHT] > share[3] > 0  # right, towards the rays' centre, beats left-down
    # (10, 10) is on the left ray; (11, 10) itself vanished, one cell from its rays
    assert distance[STAY] == 0.0 and distance[RIGHT] == pytest.approx(1 / 40)
    obs = env.step({"uav_0": STAY, "uav_1": STAY})[0]["uav_0"]  # the cue is the observation's last part
    np.testing.assert_allclose(
        obs[EgoLayout.of(core.config).slices()["escape"]], core.escape_cue.features(core.t, core.uav_cell)[0, 0]
    )


def test_without_a_vanish_the_cue_is_empty_and_far():
    env, _ = crafted(uavs=[(10, 10)], targets=[(15, 15)], obs_type="ego", ego_escape_cue=True)
    act(env, STAY)
    cue = env.core.escape_cue.features(env.core.t, env.core.uav_cell)
    np.testing.assert_array_equal(cue[..., :9], 0.0)
    np.testing.assert_array_equal(cue[..., 9:], 1.0)


def test_the_layout_and_the_env_with_the_cue():
    plain, cue = (EgoLayout.of(METSConfig(obs_type="ego", ego_plan=True, ego_escape_cue=c)) for c in (False, True))
    assert cue.size == plain.size + 18 and cue.slices()["plan"] == plain.slices()["plan"]
    assert cue.slices()["escape"] == slice(plain.size, cue.size)
    env = mets_v1.parallel_env(obs_type="ego", ego_plan=True, ego_escape_cue=True, n_uavs=4, grid_size=(15, 15))
    parallel_api_test(env, num_cycles=60)
    obs, _ = env.reset(seed=3)
    assert obs["uav_0"].shape == (cue.size,)
    again, _ = mets_v1.parallel_env(obs_type="ego", ego_plan=True, ego_escape_cue=True, n_uavs=4, grid_size=(15, 15)).reset(
        seed=3
    )
    assert data_equivalence(obs, again)


def test_the_cue_needs_the_ego_observation():
    with pytest.raises(ValueError, match="ego_escape_cue is a part of the ego observation; obs_type='flat' is invalid"):
        METSConfig(ego_escape_cue=True)
    with pytest.raises(ValueError, match="ego_escape_cue=1 is invalid; allowed: True or False"):
        METSConfig(obs_type="ego", ego_escape_cue=1)


@pytest.mark.parametrize("follow", [-1, 1.5, True])
def test_a_bad_escape_cue_follow_is_refused(follow):
    with pytest.raises(ValueError, match=f"escape_cue_follow={follow!r} is invalid; allowed: an integer >= 0"):
        METSConfig(obs_type="ego", ego_escape_cue=True, escape_cue_follow=follow)
