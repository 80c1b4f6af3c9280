"""The RL Zoo's own tools on our logs: ``rl_zoo3.plots`` in agent-steps on ``logs/`` and on the protocol's output
folder (its runs linked as ``OUT/ALGO/METS-v1_S``), and ``enjoy`` / ``evaluate`` loading the checkpoints of
``--save-freq`` and a protocol's seeds."""

from __future__ import annotations

import pickle
import subprocess
import sys

import numpy as np
import pytest

#: one pytest-xdist worker runs this module (with --dist loadgroup), so its module fixture is built once
pytestmark = pytest.mark.xdist_group("test_zoo_plots")

TINY = ["-n", "1200", "--eval-freq", "300", "--eval-episodes", "2", "--env-kwargs", "max_steps:10"]
TINY += ["-params", "n_envs:2", "n_steps:50", "batch_size:300", "n_epochs:1"]  # rollouts of 50 x 6 = 300 agent-steps


def _run(module, *args, cwd):
    return subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True, cwd=cwd, timeout=600)


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    cwd = tmp_path_factory.mktemp("zoo")
    args = [a if a != "1200" else "1100" for a in TINY]  # -n 1100: 4 rollouts of 300 agent-steps, 100 past -n
    proc = _run("sb3_mets.train", "--algo", "mappo", "-f", "logs", "--seed", "1", "--save-freq", "600", *args, cwd=cwd)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "training runs 1200 agent-steps (400 env steps), 100 agent-steps (33.3333 env steps) past -n" in proc.stdout
    return cwd


@pytest.fixture(scope="module")
def protocol(tmp_path_factory):
    from sb3_mets.experiments.jobs import TrainJob

    out = tmp_path_factory.mktemp("paper")
    params = ("n_envs:2", "n_steps:50", "batch_size:300", "n_epochs:1")
    for seed in (1, 2):
        job = TrainJob("mappo", seed, 1200, str(out), eval_freq=300, eval_episodes=2, params=params)
        job.run()
        job.run()  # reused: the link stays as it is
    return out


def _zoo_plot(monkeypatch, tool, *argv):
    """Run an rl_zoo3 plotting script in this process, as ``sb3_mets.plots`` imports it; the figures it would show."""
    pytest.importorskip("seaborn", reason="the plots extra (pip install -e '.[plots]') is not installed")
    pytest.importorskip("pandas", reason="the plots extra (pip install -e '.[plots]') is not installed")
    pytest.importorskip("scipy", reason="the plots extra (pip install -e '.[plots]') is not installed")
    from matplotlib import pyplot as plt

    from sb3_mets.plots import zoo_function

    main = zoo_function(tool)
    shown = []
    monkeypatch.setattr(plt, "show", lambda *a, **k: shown.append(plt.gcf()))
    monkeypatch.setattr(sys, "argv", ["zoo", *argv])
    plt.close("all")
    main()
    return shown


@pytest.mark.slow
def test_monitor_counts_agent_steps_as_the_budget_and_evaluations_do(logs):
    from stable_baselines3.common.monitor import load_results

    run = logs / "logs" / "mappo" / "METS-v1_1"
    frame = load_results(str(run))
    assert (frame["l"] == 3 * frame["length"]).all()  # agent-steps of a team episode of `length` env steps
    assert frame["l"].sum() == 1200 == np.load(run / "evaluations.npz")["timesteps"][-1]


@pytest.mark.slow
def test_plot_train_on_logs_in_agent_steps(logs, monkeypatch):
    shown = _zoo_plot(monkeypatch, "plot_train", "-a", "mappo", "-e", "METS-v1", "-f", str(logs / "logs"), "-w", "2")
    (line,) = shown[0].axes[0].get_lines()
    x = line.get_xdata()
    assert x[-1] == 1200 and np.all(np.diff(x) == 30)  # a copy's episode: 10 env steps of 3 UAVs, 30 agent-steps


@pytest.mark.slow
def test_all_plots_on_logs_and_on_the_protocols_runs(logs, protocol, monkeypatch, capsys, tmp_path):
    for folder, trials in ((logs / "logs", 1), (protocol, 2)):
        post = tmp_path / f"post{trials}"
        _zoo_plot(monkeypatch, "all_plots", "-a", "mappo", "-e", "METS-v1", "-f", str(folder), "--no-display", "-o", str(post))
        table = capsys.readouterr().out
        assert "0.0 +/- 0.0" not in table
        with open(f"{post}.pkl", "rb") as f:
            curve = pickle.load(f)["METS-v1"][f"MAPPO-{folder}"]
        assert curve["timesteps"].tolist() == [300, 600, 900, 1200]  # agent-steps, as -n counts
        assert curve["mean_per_eval"].shape == (4, trials)  # the protocol's seeds are the Zoo's runs, merged
    assert (protocol / "mappo" / "METS-v1_2" / "evaluations.npz").is_file()
    assert (protocol / "mappo" / "METS-v1_2").resolve() == (protocol / "runs" / "seed_2" / "mappo" / "METS-v1_1")


@pytest.mark.slow
def test_load_checkpoints_as_the_zoos_enjoy(logs):
    run = logs / "logs" / "mappo" / "METS-v1_1"
    assert sorted(p.name for p in run.glob("rl_model_*_steps.zip")) == ["rl_model_1200_steps.zip", "rl_model_600_steps.zip"]
    common = ["--algo", "mappo", "-f", "logs", "--episodes", "1"]
    proc = _run("sb3_mets.enjoy", *common, "--no-render", "--load-checkpoint", "600", cwd=logs)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "rl_model_600_steps.zip" in proc.stdout
    proc = _run("sb3_mets.evaluate", *common, "--load-last-checkpoint", "--out", "last", cwd=logs)
    assert proc.returncode == 0 and "rl_model_1200_steps.zip" in proc.stdout, proc.stderr[-2000:]
    proc = _run("sb3_mets.enjoy", *common, "--load-checkpoint", "700", cwd=logs)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "no rl_model_700_steps.zip; available: 600, 1200" in proc.stderr
    proc = _run("sb3_mets.evaluate", *common, "--load-best", "--load-last-checkpoint", cwd=logs)
    assert proc.returncode == 2 and "not allowed with argument" in proc.stderr


@pytest.mark.slow
def test_enjoy_and_evaluate_fly_a_protocol_seed_through_its_zoo_link(protocol):
    common = ["--algo", "mappo", "-f", str(protocol), "--episodes", "1"]
    proc = _run("sb3_mets.enjoy", *common, "--exp-id", "2", "--no-render", cwd=protocol)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert f"{protocol}/mappo/METS-v1_2/METS-v1.zip" in proc.stdout and "coverage_rate" in proc.stdout
    proc = _run("sb3_mets.evaluate", *common, "--out", "latest", cwd=protocol)  # no --exp-id: the latest, seed 2
    assert proc.returncode == 0 and "METS-v1_2" in proc.stdout, proc.stderr[-2000:]


def test_the_zoo_links_survive_a_copy_of_the_tree(protocol, tmp_path):
    import shutil

    from sb3_mets.experiments.jobs import TrainJob

    copy = tmp_path / "copy"
    shutil.copytree(protocol, copy)  # links become real folders
    link = copy / "mappo" / "METS-v1_1"
    assert link.is_dir() and not link.is_symlink()
    TrainJob("mappo", 1, 1200, str(copy), eval_freq=300).link_zoo_run()
    assert link.is_symlink() and link.resolve() == (copy / "runs" / "seed_1" / "mappo" / "METS-v1_1").resolve()


#: evaluation timesteps of three runs of 1200 agent-steps, evaluated every 300: run 2 was stopped at 390 and resumed,
#: so that its evaluations count 300 from there (690, 990) and it has one evaluation fewer
RESUMED = {1: [300, 600, 900, 1200], 2: [300, 690, 990], 3: [300, 600, 900, 1200]}


@pytest.fixture
def resumed_runs(tmp_path):
    """``fake/mappo/METS-v1_S`` with the evaluations of :data:`RESUMED`: an evaluation's return is timesteps / 10
    (run 3: 30 more), over 2 episodes."""
    for seed, timesteps in RESUMED.items():
        run = tmp_path / "fake" / "mappo" / f"METS-v1_{seed}"
        run.mkdir(parents=True)
        t = np.array(timesteps)
        results = np.repeat((t / 10 + (30 if seed == 3 else 0))[:, None], 2, axis=1)
        np.savez(run / "evaluations.npz", timesteps=t, results=results, ep_lengths=np.full_like(results, 30))
    return tmp_path


def _all_plots(folder, *flags):
    return ["all_plots", "-a", "mappo", "-e", "METS-v1", "-f", str(folder), "-max", "1200", "-print", *flags]


def _last_evaluation(table: str) -> str:
    """The METS-v1 cell of the Zoo's table: mean +/- standard error of the runs' last evaluations."""
    return next(line for line in table.splitlines() if line.startswith("|METS-v1")).split("|")[2].strip()


def test_all_plots_merges_a_resumed_run_with_fewer_evaluations_given_min(resumed_runs, monkeypatch, capsys):
    pytest.importorskip("seaborn", reason="the plots extra (pip install -e '.[plots]') is not installed")
    from sb3_mets.plots import main

    monkeypatch.chdir(resumed_runs)
    post = resumed_runs / "post"
    assert main(_all_plots("fake", "--save", "curves.png")) == 0  # no -min: the Zoo keeps the runs of most evaluations
    out = capsys.readouterr().out
    assert "METS-v1-MAPPO-fake: 2\n" in out and _last_evaluation(out) == "135 +/- 11"  # runs 1 and 3: (120 + 150) / 2
    assert main(_all_plots("fake", "-min", "900", "-o", str(post), "--save", "curves.png")) == 0
    out = capsys.readouterr().out
    assert "METS-v1-MAPPO-fake: 3\n" in out and _last_evaluation(out) == "103 +/- 7"  # (90 + 99 + 120) / 3
    assert "wrote curves.png" in out and (resumed_runs / "curves.png").stat().st_size > 0
    with open(f"{post}.pkl", "rb") as f:
        curve = pickle.load(f)["METS-v1"]["MAPPO-fake"]
    assert curve["timesteps"].tolist() == [300, 690, 990]  # the run of fewest evaluations gives the x-axis
    # each run's curve (in the Zoo's order of the folders): the others' evaluations nearest to those, 300, 600, 900
    assert sorted(map(tuple, curve["mean_per_eval"].T.tolist())) == [(30, 60, 90), (30, 69, 99), (60, 90, 120)]


@pytest.mark.slow
def test_the_plots_write_an_image_without_a_display(resumed_runs):
    pytest.importorskip("seaborn", reason="the plots extra (pip install -e '.[plots]') is not installed")
    import os

    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")} | {"MPLBACKEND": "Agg"}
    argv = [sys.executable, "-m", "sb3_mets.plots", *_all_plots("fake", "-min", "900", "--save", "out/curves.png")]
    (resumed_runs / "out").mkdir()
    proc = subprocess.run(argv, capture_output=True, text=True, cwd=resumed_runs, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "METS-v1-MAPPO-fake: 3" in proc.stdout and "wrote out/curves.png" in proc.stdout
    png = (resumed_runs / "out" / "curves.png").read_bytes()
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 10_000


def test_no_display_and_no_file_asked_says_so(resumed_runs, monkeypatch, capsys):
    pytest.importorskip("seaborn", reason="the plots extra (pip install -e '.[plots]') is not installed")
    import matplotlib

    from sb3_mets.plots import main

    matplotlib.use("Agg")
    monkeypatch.chdir(resumed_runs)
    assert main(_all_plots("fake", "-min", "900")) == 0
    err = capsys.readouterr().err.splitlines()
    note = "sb3_mets.plots: matplotlib's backend is agg (no display): nothing shown; --save FILE.png writes the figures"
    assert err[-1] == note
    assert main(_all_plots("fake", "-min", "900", "--no-display")) == 0  # asked for no window: nothing to say
    assert "no display" not in capsys.readouterr().err
    assert sorted(p.name for p in resumed_runs.iterdir()) == ["fake"]


def test_save_figures_names_each_of_several_by_its_label(tmp_path):
    from matplotlib import pyplot as plt

    from sb3_mets.plots import save_figures

    plt.close("all")
    plt.figure("Results METS-v1")
    plt.figure("Sensitivity plot")
    written = save_figures(str(tmp_path / "zoo.png"))
    assert written == [str(tmp_path / "zoo_Results_METS-v1.png"), str(tmp_path / "zoo_Sensitivity_plot.png")]
    assert all((tmp_path / name).stat().st_size > 0 for name in written) and plt.get_fignums() == []


def test_plots_help_and_a_wrong_tool(capsys):
    from sb3_mets.plots import main

    assert main(["-h"]) == 0
    assert "all_plots" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit_info:
        main(["plot_everything"])
    assert exit_info.value.code == 2 and "invalid choice" in capsys.readouterr().err
