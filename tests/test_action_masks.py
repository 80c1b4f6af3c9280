"""Action masks: the moves that do not end within d_safe of a *known* obstacle, on a hand-placed layout."""

from __future__ import annotations

import numpy as np
import pytest
from handmade import act, crafted

from sb3_mets.envs import build_vec_env
from sb3_mets.envs.geometry import ACTION_DELTAS

STAY = 8


def _expected(uav, obstacles, d_safe=1.0, grid=20):
    """Each move's end cell (clipped at the border) against the obstacles, written out."""
    out = []
    for k, (dx, dy) in enumerate(ACTION_DELTAS):
        x, y = min(max(uav[0] + dx, 0), grid - 1), min(max(uav[1] + dy, 0), grid - 1)
        near = any((x - ox) ** 2 + (y - oy) ** 2 <= d_safe**2 + 1e-9 for ox, oy in obstacles)
        out.append(k == STAY or not near)
    return out


def test_masks_of_a_hand_placed_layout():
    # obstacle (5, 5) is inside UAV 0's LSFV window (known); (15, 15) is 10 cells from every UAV (unknown)
    env, _ = crafted(uavs=[(5, 7), (6, 6), (0, 19)], targets=[(10, 10)], obstacles=[(5, 5), (15, 15)])
    assert env.known_obstacles[5, 5] and not env.known_obstacles[15, 15]
    masks = env.action_masks()
    assert masks.shape == (3, 9) and masks.dtype == bool
    assert masks[0].tolist() == _expected((5, 7), [(5, 5)])  # down (5, 6) is at distance 1: masked
    assert masks[0].tolist() == [True, True, True, True, False, True, True, True, True]
    # (6, 6): left-down (5, 5), down (6, 5) and left (5, 6) end within 1 of (5, 5); stay is allowed although
    # the UAV itself is at sqrt(2)
    assert masks[1].tolist() == _expected((6, 6), [(5, 5)])
    assert masks[1].tolist() == [True, True, True, False, False, True, False, True, True]
    assert masks[2].all()  # (0, 19): nothing known near
    assert np.array_equal(env.action_mask("uav_1"), masks[1])


def test_masks_never_use_unknown_obstacles_and_follow_discovery():
    env, _ = crafted(uavs=[(10, 19)], targets=[(0, 10)], obstacles=[(10, 13)], obstacle_radius=4)
    assert not env.known_obstacles[10, 13] and env.action_masks()[0].all()  # 6 cells away: not yet seen
    act(env, 4)  # down to (10, 18): the obstacle 5 cells away, still outside the 9 x 9 window
    assert env.action_masks()[0].all()
    act(env, 4)  # (10, 17): 4 away, inside the window: known
    assert env.known_obstacles[10, 13]
    act(env, 4)  # (10, 16)
    act(env, 4)  # (10, 15): down (10, 14) is within 1 of (10, 13)
    assert env.action_masks()[0].tolist() == _expected((10, 15), [(10, 13)])
    assert not env.action_masks()[0][4]


@pytest.mark.parametrize("kind", ["native", "supersuit"])
def test_vec_envs_give_one_mask_per_slot(kind):
    venv = build_vec_env(3, seed=4, vec_env=kind, n_obstacles=40)
    venv.reset()
    rng = np.random.default_rng(0)
    for _ in range(10):
        masks = np.stack(venv.env_method("action_masks"))  # what sb3-contrib's get_action_masks does
        assert masks.shape == (9, 9) and masks[:, 8].all()
        for s in range(9):
            copy, uav = divmod(s, 3)
            known = np.argwhere(venv.get_attr("known_obstacles", s)[0])
            cell = venv.get_attr("uav_cells", s)[0][uav]
            assert masks[s].tolist() == _expected(tuple(cell), [tuple(o) for o in known])
        venv.step(rng.integers(0, 9, 9))
    native = build_vec_env(3, seed=4, n_obstacles=40)
    superv = build_vec_env(3, seed=4, vec_env="supersuit", n_obstacles=40)
    native.reset(), superv.reset()
    for _ in range(5):
        assert np.array_equal(native.action_masks(), superv.action_masks())
        a = rng.integers(0, 9, 9)
        native.step(a), superv.step(a)


def test_maskable_ppo_never_takes_a_masked_move():
    from sb3_contrib import MaskablePPO
    from stable_baselines3.common.callbacks import BaseCallback

    class CheckMasks(BaseCallback):
        def __init__(self):
            super().__init__()
            self.masked_moves = self.checked = 0

        def _on_step(self) -> bool:
            # the actions just taken, against the masks of the observations they were chosen on
            actions = self.locals["actions"].reshape(-1)
            masks = self.locals["action_masks"]
            self.masked_moves += int((~masks[np.arange(len(actions)), actions]).sum())
            self.checked += int((~masks).any(axis=1).sum())
            return True

    venv = build_vec_env(2, seed=3, n_obstacles=60, max_steps=20)
    check = CheckMasks()
    MaskablePPO("MlpPolicy", venv, n_steps=40, batch_size=80, n_epochs=1, seed=1).learn(480, callback=check)
    assert check.checked > 20  # slots that had a masked move
    assert check.masked_moves == 0
