"""Pictures a person can read: the belief map's key, one legend entry per UAV in its trail's
colour, UAVs in one cell all visible, integer ticks on the grid."""

from __future__ import annotations

import numpy as np
from matplotlib.colors import to_rgba

from sb3_mets.envs import mets_v1
from sb3_mets.envs.rendering import uav_marker_positions


def _rendered(moves, steps=3, **config):
    env = mets_v1.parallel_env(render_mode="rgb_array", **config)
    env.reset(seed=1)
    for _ in range(steps):
        env.step({a: m for a, m in zip(env.agents, moves)})
    image = env.render()
    return env, image, env._renderer.fig


def test_one_legend_entry_per_uav_in_its_trails_colour():
    env, image, fig = _rendered((7, 1, 8), n_uavs=3)
    assert image.ndim == 3 and image.shape[2] == 3
    ax = fig.axes[0]
    handles, labels = ax.get_legend_handles_labels()
    uav = {label: h for h, label in zip(handles, labels) if label.startswith("uav_")}
    assert sorted(uav) == ["uav_0", "uav_1", "uav_2"] == env.possible_agents
    trails = [line for line in ax.get_lines() if len(line.get_xdata()) == 4]  # reset + 3 steps
    assert len(trails) == 3
    for u, trail in enumerate(trails):
        marker = uav[f"uav_{u}"].get_facecolor()[0]
        assert np.allclose(marker, to_rgba(trail.get_color())), u
        assert (trail.get_xdata()[-1], trail.get_ydata()[-1]) == tuple(env.core.uav_xy[0, u])  # the trail ends at it
    assert len({tuple(h.get_facecolor()[0]) for h in uav.values()}) == 3  # three colours, not one black "UAV"


def test_the_belief_map_has_a_colour_key_and_integer_ticks():
    _, _, fig = _rendered((7, 1, 8))
    ax, key = fig.axes[0], fig.axes[1]
    (shading,) = ax.get_images()
    assert key is shading.colorbar.ax and shading.get_clim() == (0.0, 1.0)
    assert "belief" in key.get_ylabel()
    for ticks in (ax.get_xticks(), ax.get_yticks()):
        visible = ticks[(ticks >= -0.5) & (ticks <= 19.5)]
        assert len(visible) >= 3 and np.all(visible == np.round(visible)), ticks


def test_uavs_in_one_cell_are_all_drawn_apart_inside_it():
    _, _, fig = _rendered((8, 8, 7), steps=2)  # uav_0 and uav_1 stay at the base, uav_2 flies off
    ax = fig.axes[0]
    handles, labels = ax.get_legend_handles_labels()
    at = {label: h.get_offsets()[0] for h, label in zip(handles, labels) if label.startswith("uav_")}
    assert not np.allclose(at["uav_0"], at["uav_1"])  # both visible
    for u in ("uav_0", "uav_1"):
        assert np.all(np.abs(at[u] - (0, 0)) < 0.5)  # each inside the base cell
    assert np.allclose(at["uav_2"], (2, 0))  # alone in its cell: at the centre


def test_marker_positions_spread_only_shared_cells():
    cells = np.array([[3, 3], [5, 1], [3, 3], [3, 3]])
    out = uav_marker_positions(cells)
    assert np.allclose(out[1], (5, 1))
    shared = out[[0, 2, 3]]
    assert len({tuple(np.round(p, 6)) for p in shared}) == 3
    assert np.allclose(np.linalg.norm(shared - (3, 3), axis=1), 0.28)
