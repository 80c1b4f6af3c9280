"""The protocol's figures say on themselves what they show: bands, the actor timed, layout;
and they read at the size they are shown at: every text at least 10 px when the PNG is shown 900 px wide (the
README, the docs pages), an axis label on every plot, legends outside the data, visible scan states."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.text import Text

from sb3_mets.experiments import figures

_save = figures._save  # the real one: the fixture below replaces it


@pytest.fixture
def drawn(monkeypatch):
    """The matplotlib figures the plotting functions save, instead of their files."""
    kept = []
    monkeypatch.setattr(figures, "_save", lambda fig, path: kept.append(fig) or path)
    return kept


def _monitor(folder, lengths, rewards):
    folder.mkdir(parents=True)
    with open(folder / "monitor.csv", "w") as f:
        f.write('#{"t_start": 0, "env_id": "METS-v1"}\n')
        writer = csv.DictWriter(f, fieldnames=["r", "l", "t", "episode_reward", "length", "collisions"])
        writer.writeheader()
        for n, r in zip(lengths, rewards):
            writer.writerow({"r": r, "l": 3 * n, "t": 0.0, "episode_reward": r, "length": n, "collisions": n - r})


def _plots(fig):
    """The figure's visible axes, colour keys left out."""
    return [a for a in fig.axes if a.get_visible() and not hasattr(a, "_colorbar")]


def _assert_readable(fig, tmp_path):
    """Saved as the protocol saves it: every text >= MIN_TEXT_PX at SHOWN_PX wide, every plot labelled on both
    axes, one figure legend that overlaps no plot."""
    from PIL import Image

    path = _save(fig, str(tmp_path / "figure.png"))
    with Image.open(path) as image:
        width = image.size[0]
    shown = min(1.0, figures.SHOWN_PX / width)  # a narrower picture is shown at its own size
    texts = [t for t in fig.findobj(Text) if t.get_visible() and t.get_text().strip()]
    smallest = min(t.get_fontsize() for t in texts)
    assert smallest * fig.dpi / 72 * shown >= figures.MIN_TEXT_PX, (smallest, fig.dpi, width)
    for ax in _plots(fig):
        assert ax.get_xlabel().strip() and ax.get_ylabel().strip(), ax.get_title()
        assert ax.get_legend() is None  # no legend inside a plot
    (legend,) = fig.legends
    canvas = FigureCanvasAgg(fig)
    canvas.draw()  # laid out as saved
    renderer = canvas.get_renderer()
    box = legend.get_window_extent(renderer)
    for ax in fig.axes:
        if ax.get_visible():
            assert not box.overlaps(ax.get_window_extent(renderer)), ax.get_title()
    return width


def test_training_curves_say_what_their_band_is_and_bin_env_steps(tmp_path, drawn):
    _monitor(tmp_path / "a", [10] * 10, np.arange(10.0))
    _monitor(tmp_path / "b", [10] * 10, np.arange(10.0) + 2)
    edges = np.linspace(0, 100, 3)
    curve = figures.training_curve(str(tmp_path / "a"), "episode_reward", edges)
    assert curve.tolist() == [1.5, 6.5]  # bins of env steps (`length`), not of agent-steps (`l`)
    figures.plot_curves({"mappo": [str(tmp_path / "a"), str(tmp_path / "b")]}, {"episode_reward": "reward"}, 100, "x", {})
    fig = drawn[0]
    (ax,) = _plots(fig)
    (legend,) = fig.legends  # the figure's, below the plot
    assert "band: ± 1 std over seeds" in legend.get_title().get_text()
    assert [t.get_text() for t in legend.get_texts()] == ["mappo (2 seeds)"]
    assert "env steps" in ax.get_xlabel() and ax.get_ylabel() == figures.YLABELS["episode_reward"]
    _assert_readable(fig, tmp_path)


def test_fig9s_panels_share_one_legend_below_them(tmp_path, drawn):
    runs = {}
    for algo in ("iql", "qmix", "maddpg", "matd3", "mappo", "ets_mappo", "stee_mappo", "gcla_mappo"):
        _monitor(tmp_path / algo, [10] * 12, np.arange(12.0))
        runs[algo] = [str(tmp_path / algo)]
    metrics = {"episode_reward": "(a) reward", "collisions": "(b) collisions", "length": "(c) length"}
    figures.plot_curves(runs, metrics, 120, "x", {"ets_mappo": "ETS-MAPPO"})
    fig = drawn[0]
    plots = _plots(fig)
    assert [a.get_title() for a in plots] == list(metrics.values())  # the fourth panel hidden
    assert [a.get_ylabel() for a in plots[:2]] == [figures.YLABELS["episode_reward"], figures.YLABELS["collisions"]]
    assert plots[2].get_ylabel() == "length (per episode)"  # a metric without a label of its own
    (legend,) = fig.legends
    labels = [t.get_text() for t in legend.get_texts()]
    assert sorted(labels) == sorted(f"{'ETS-MAPPO' if a == 'ets_mappo' else a} (1 seed)" for a in runs)
    # 2 rows of 4, handed to matplotlib column by column, so that they read row by row as the runs came
    assert labels[0::2] == ["iql (1 seed)", "qmix (1 seed)", "maddpg (1 seed)", "matd3 (1 seed)"]
    assert _assert_readable(fig, tmp_path) > figures.SHOWN_PX  # shown shrunk, and still legible


def test_decision_times_name_the_actor_and_both_series(drawn, tmp_path):
    rows = [{"n_uavs": u, "grid": 20, "ms_per_uav": 0.05, "onnx_ms_per_uav": 0.015} for u in (3, 4)]
    rows += [{"n_uavs": 3, "grid": g, "ms_per_uav": 0.05 + g / 1e3} for g in (30, 40)]  # no ONNX figure there
    figures.plot_decision_times(rows, "x")
    fig = drawn[0]
    assert "ETS-MAPPO actor" in fig.get_suptitle()
    by_uavs, by_grid = fig.axes
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == ["SB3 predict (torch)", "ONNX Runtime (exported actor)"]
    (sb3, onnx) = by_uavs.get_lines()
    assert sb3.get_xdata().tolist() == [3, 4] and onnx.get_ydata().tolist() == [0.015, 0.015]
    assert [line.get_xdata().tolist() for line in by_grid.get_lines()] == [[20, 30, 40], [20]]
    assert by_grid.get_lines()[1].get_color() == onnx.get_color()  # one colour per series in both panels
    _assert_readable(fig, tmp_path)


def test_snapshots_two_a_row_with_their_statistics_one_key_and_one_legend(drawn, tmp_path):
    from sb3_mets.envs.rendering import BELIEF_LABEL
    from sb3_mets.runs.evaluation.policies import load_policy

    policy, env_kwargs = load_policy("lawnmower", None, {"max_steps": 12})
    figures.plot_snapshots(policy, env_kwargs, 3, "x", steps=(1, 4, 8, 12), title="t")
    fig = drawn[0]
    panels = _plots(fig)
    titles = [a.get_title().splitlines() for a in panels]
    assert [t[0] for t in titles] == ["time step 1", "time step 4", "time step 8", "time step 12"]
    assert all("coverage" in t[1] and "collisions" in t[2] for t in titles)  # the statistics under each title
    rows = sorted({round(a.get_position().y0, 3) for a in panels})
    assert len(rows) == 2  # 2 x 2
    assert [a.get_xlabel() for a in panels] == ["x (cells)"] * 4 and [a.get_ylabel() for a in panels] == ["y (cells)"] * 4
    (key,) = [a for a in fig.axes if hasattr(a, "_colorbar")]  # one colour key for the four maps
    assert key.get_ylabel() == BELIEF_LABEL
    # the cells not yet scanned: hatched, one square each, fewer as the episode goes on
    unscanned = [[c for c in a.collections if c.get_label() == "not yet scanned"] for a in panels]
    assert all(len(c) == 1 and c[0].get_hatch() for c in unscanned)
    counts = [len(c[0].get_paths()) for c in unscanned]
    assert counts[0] > counts[-1] and counts == sorted(counts, reverse=True)
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert legend[0] == "not yet scanned" and {"uav_0", "uav_1", "uav_2", "target (unfound)"} <= set(legend)
    _assert_readable(fig, tmp_path)


def test_the_renderers_map_is_labelled_and_hatches_the_unscanned_cells():
    from sb3_mets.envs import mets_v1

    env = mets_v1.parallel_env(render_mode="rgb_array")
    env.reset(seed=1)
    env.step({a: 7 for a in env.agents})
    env.render()
    ax = env._renderer.fig.axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x (cells)", "y (cells)")
    (hatched,) = [c for c in ax.collections if c.get_label() == "not yet scanned"]
    assert hatched.get_hatch() and len(hatched.get_paths()) == int((~env.core.grid(env.core.scanned)[0]).sum())
    assert "not yet scanned" in [t.get_text() for t in ax.get_legend().get_texts()]
    env.close()
