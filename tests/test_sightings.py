"""The team plan's sightings (docs/environment.md, "The team's plan"): cells whose b rose at its last change and is
at most ε, worth ``plan_sighting_bonus`` bits more to the plan and to the greedy planner."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mets.envs import METSConfig
from sb3_mets.envs.belief import entropy
from sb3_mets.envs.core import METSCore
from sb3_mets.envs.sightings import Sightings
from sb3_mets.envs.vec_env import build_vec_env
from sb3_mets.heuristics import GreedyEntropy

STAY = 8


def test_a_sighting_is_a_rise_at_the_last_change_below_the_threshold():
    s = Sightings(1, 4, confirm_threshold=0.85)
    s.reset(np.array([0]), np.array([[0.5, 0.5, 0.5, 0.5]], dtype=np.float32))
    assert not s.cells().any()
    s.update(np.array([[0.1, 0.9, 0.5, 0.5]], dtype=np.float32))  # fell; rose above ε (a search); unchanged
    np.testing.assert_array_equal(s.cells(), [[False, False, False, False]])
    s.update(np.array([[0.5, 0.9, 0.5, 0.5]], dtype=np.float32))  # rose below ε; the others unchanged
    np.testing.assert_array_equal(s.cells(), [[True, False, False, False]])
    s.update(np.array([[0.5, 0.5, 0.5, 0.5]], dtype=np.float32))  # unchanged: still sighted; the second fell
    np.testing.assert_array_equal(s.cells(), [[True, False, False, False]])
    s.update(np.array([[0.1, 0.5, 0.5, 0.5]], dtype=np.float32))  # an empty report lowers it again
    assert not s.cells().any()


def _core(bonus: float) -> METSCore:
    cfg = METSConfig(grid_size=(10, 10), n_uavs=1, n_targets=1, n_obstacles=0, escape_attempts=0, plan_sighting_bonus=bonus)
    core = METSCore(cfg, 1)
    core.seed([0])
    core.reset()
    core.place(0, targets=[(9, 9)], uavs=[(2, 2)])
    return core


def test_a_target_in_a_cell_seen_empty_is_sighted_and_worth_the_bonus():
    core = _core(5.0)
    cell = core.geometry.cells([(2, 2)], "cell")[0]
    core.step([[STAY]])  # the disc around (2, 2) is seen empty
    assert core.tepm.belief[0, cell] == pytest.approx(0.1)
    core.place(0, targets=[(2, 2)])  # a target stands in a cell seen empty, as after an escape
    core.step([[STAY]])  # its "target" report raises b to 0.5, below ε: no search yet, a sighting
    assert core.tepm.belief[0, cell] == pytest.approx(0.5)
    assert core.tally.first[0] == 0
    np.testing.assert_array_equal(np.flatnonzero(core.sightings.cells()[0]), [cell])
    plan = core.team_plan()
    disc = core.geometry.scan_disc[cell]
    bits = entropy(core.tepm.belief32[0].astype(np.float64))[disc[disc < core.n_cells]].sum()
    assert plan.gain[0, 0, STAY] == pytest.approx(bits + 5.0, rel=1e-6)
    core.step([[STAY]])  # b 0.9 > ε: searched, no longer a sighting
    assert core.tally.first[0] == 1
    assert not core.sightings.cells().any()


def test_without_the_bonus_the_core_keeps_no_sightings():
    core = _core(0.0)
    assert core.sightings is None
    core.step([[STAY]])
    plan = core.team_plan()
    h = entropy(core.tepm.belief32[0].astype(np.float64))
    disc = core.geometry.scan_disc[core.uav_cell[0, 0]]
    assert plan.gain[0, 0, STAY] == pytest.approx(h[disc[disc < core.n_cells]].sum(), rel=1e-6)


@pytest.mark.parametrize("bad", [-1.0, "5", None])
def test_a_bad_bonus_is_refused_naming_the_key(bad):
    with pytest.raises(ValueError, match="plan_sighting_bonus"):
        METSConfig(plan_sighting_bonus=bad)


@pytest.mark.parametrize("bonus", [{"plan_sighting_bonus": 5.0}, {"plan_sighting_bonus": 5.0, "plan_escape_bonus": 1.0}])
def test_the_planner_follows_the_sightings_across_the_vecenvs_resets(bonus):
    """On the VecEnv, whose copies start again as their episodes end, the planner's moves from its observations
    stay the core's plan: it starts its sightings (and escape cue) again where ``episode_start`` says so."""
    venv = build_vec_env(2, seed=3, monitor=False, n_uavs=4, max_steps=12, **bonus)
    planner = GreedyEntropy(venv)
    core = venv.core
    obs, starts = venv.reset(), np.ones(venv.num_envs, dtype=bool)
    sighted = 0
    for _ in range(30):  # two resets of each copy
        actions, _ = planner.predict(obs, episode_start=starts)
        np.testing.assert_array_equal(actions.reshape(2, 4), core.team_plan().moves)
        sighted += int(core.sightings.cells().sum())
        obs, _, starts, _ = venv.step(actions)
    venv.close()
    assert sighted > 0  # the flights made sightings for the comparison to cover


def test_the_escape_bonus_adds_its_bits_at_the_cues_candidates():
    """With ``plan_escape_bonus`` the core keeps the escape cue (without it in the observation), and a move's gain
    is its footprint's entropy plus the bonus per candidate in it."""
    cfg = METSConfig(n_uavs=4, plan_escape_bonus=0.5)
    core = METSCore(cfg, 4)
    core.seed([11, 12, 13, 14])
    core.reset()
    assert core.escape_cue is not None and core.sightings is None
    seen = 0
    for _ in range(cfg.max_steps - 1):
        plan = core.team_plan()
        cand = core.escape_cue.candidates(core.t)[:, : core.n_cells]
        h = entropy(core.tepm.belief32[:, : core.n_cells].astype(np.float64))
        i = int(np.argmax(cand.sum(axis=1)))  # the copy with the most candidates, its first UAV (planned first)
        disc = core.geometry.scan_disc[core.geometry.move[core.uav_cell[i, 0]]]  # (9, D), off the map: the sink
        on = disc < core.n_cells
        cell = np.where(on, disc, 0)
        expected = np.where(on, h[i][cell] + 0.5 * cand[i][cell], 0.0).sum(axis=1)
        np.testing.assert_allclose(plan.gain[i, 0], expected, rtol=1e-6)
        seen += int(cand.sum())
        core.step(plan.moves)
    assert seen > 0  # the flights made candidates for the comparison to cover


def test_without_the_escape_bonus_or_the_cue_the_core_keeps_no_cue():
    assert METSCore(METSConfig(), 1).escape_cue is None


@pytest.mark.parametrize("bad", [-0.1, "1", None])
def test_a_bad_escape_bonus_is_refused_naming_the_key(bad):
    with pytest.raises(ValueError, match="plan_escape_bonus"):
        METSConfig(plan_escape_bonus=bad)


def test_the_planner_starts_again_on_a_reset_map_without_episode_start():
    """Called without ``episode_start``, the planner starts a copy's sightings again when its belief map is the
    reset's (the prior everywhere), so that the last episode's sightings do not carry over."""
    venv = build_vec_env(1, seed=5, monitor=False, n_uavs=4, max_steps=12, plan_sighting_bonus=5.0)
    planner = GreedyEntropy(venv)
    obs = venv.reset()
    for _ in range(30):  # two resets
        actions, _ = planner.predict(obs)
        np.testing.assert_array_equal(actions.reshape(1, 4), venv.core.team_plan().moves)
        obs, _, _, _ = venv.step(actions)
    venv.close()
