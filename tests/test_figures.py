"""The protocol's figures say on themselves what they show (issue 18, item 8): bands, the actor timed, layout."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from sb3_mets.experiments import figures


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
        writer = csv.DictWriter(f, fieldnames=["r", "l", "t", "episode_reward", "length"])
        writer.writeheader()
        for n, r in zip(lengths, rewards):
            writer.writerow({"r": r, "l": 3 * n, "t": 0.0, "episode_reward": r, "length": n})


def test_training_curves_say_what_their_band_is_and_bin_env_steps(tmp_path, drawn):
    _monitor(tmp_path / "a", [10] * 10, np.arange(10.0))
    _monitor(tmp_path / "b", [10] * 10, np.arange(10.0) + 2)
    edges = np.linspace(0, 100, 3)
    curve = figures.training_curve(str(tmp_path / "a"), "episode_reward", edges)
    assert curve.tolist() == [1.5, 6.5]  # bins of env steps (`length`), not of agent-steps (`l`)
    figures.plot_curves({"mappo": [str(tmp_path / "a"), str(tmp_path / "b")]}, {"episode_reward": "reward"}, 100, "x", {})
    (ax,) = [a for a in drawn[0].axes if a.get_visible()]
    legend = ax.get_legend()
    assert "band: ± 1 std over seeds" in legend.get_title().get_text()
    assert [t.get_text() for t in legend.get_texts()] == ["mappo (2 seeds)"]
    assert "env steps" in ax.get_xlabel()


def test_decision_times_name_the_actor_and_both_series(drawn):
    rows = [{"n_uavs": u, "grid": 20, "ms_per_uav": 0.05, "onnx_ms_per_uav": 0.015} for u in (3, 4)]
    rows += [{"n_uavs": 3, "grid": g, "ms_per_uav": 0.05 + g / 1e3} for g in (30, 40)]  # no ONNX figure there
    figures.plot_decision_times(rows, "x")
    fig = drawn[0]
    assert "ETS-MAPPO actor" in fig.get_suptitle()
    by_uavs, by_grid = fig.axes
    assert [t.get_text() for t in by_uavs.get_legend().get_texts()] == ["SB3 predict (torch)", "ONNX Runtime (exported actor)"]
    (sb3, onnx) = by_uavs.get_lines()
    assert sb3.get_xdata().tolist() == [3, 4] and onnx.get_ydata().tolist() == [0.015, 0.015]
    assert [line.get_xdata().tolist() for line in by_grid.get_lines()] == [[20, 30, 40], [20]]


def test_snapshots_two_a_row_at_their_own_resolution(drawn, tmp_path):
    from sb3_mets.common.runs import load_policy

    policy, env_kwargs = load_policy("lawnmower", None, {"max_steps": 12})
    figures.plot_snapshots(policy, env_kwargs, 3, "x", steps=(1, 4, 8, 12), title="t")
    fig = drawn[0]
    panels = [a for a in fig.axes if a.get_visible()]
    assert [a.get_title() for a in panels] == ["time step 1", "time step 4", "time step 8", "time step 12"]
    rows = sorted({round(a.get_position().y0, 3) for a in panels})
    assert len(rows) == 2  # 2 x 2
    frame = panels[0].get_images()[0].get_array()
    width_px = fig.get_size_inches()[0] * fig.dpi
    assert width_px >= 2 * frame.shape[1]  # each picture at (at least) its own size: nothing shrunk
