"""Errors come first and alone: a bad flag is one line (and a pointer to --help), checked before the config is
printed and before any folder is made; a bad model names its flag and path; the log names the user's config."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from sb3_mets.train import main

TINY = ["-params", "n_envs:2", "n_steps:50", "batch_size:300", "n_epochs:1"]


def test_an_argparse_error_is_one_line_and_a_pointer_to_help(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--algo", "mappo", "--bogus"])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and "usage:" not in err
    assert err.splitlines() == [
        "python -m sb3_mets.train: error: unrecognized arguments: --bogus",
        "(see: python -m sb3_mets.train --help)",
    ]


def test_train_without_an_algorithm_lists_them_and_trains_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main([]) == 2
    err = capsys.readouterr().err
    assert "--algo is required" in err and "ets_mappo, " in err and "stee_mappo_masked" in err
    assert not os.path.exists("logs")


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--env-kwargs", "max_stepz:3"], "Unknown METS config key(s) ['max_stepz']"),
        (["-params", "n_epoch:3"], "'n_epoch': not a hyperparameter of mappo"),
        (["-params", "env_kwargs:dict(n_uavz=2)"], "Unknown METS config key(s) ['n_uavz']"),
        (["-i", "bad.zip"], "-i bad.zip is not a saved model (no zip file)"),
    ],
)
def test_bad_values_stop_before_the_config_is_printed_and_leave_no_folder(flags, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.zip").write_bytes(b"not a zip")
    assert main(["--algo", "mappo", "-f", "logs", "-n", "300", *TINY, *flags]) == 2
    out, err = capsys.readouterr()
    assert message in err and "Traceback" not in err
    assert "Loading hyperparameters" not in out and "n_timesteps" not in out
    assert not os.path.exists(os.path.join("logs", "mappo"))  # no empty run nor algorithm folder


def test_a_broken_model_in_a_resumed_run_names_the_flag_and_the_file(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["--algo", "mappo", "-f", "logs", "-n", "300", "--eval-freq", "-1", *TINY]) == 0
    run = os.path.join("logs", "mappo", "METS-v1_1")
    with open(os.path.join(run, "METS-v1.zip"), "wb") as f:
        f.write(b"truncated")
    capsys.readouterr()
    assert main(["--resume", run, "-n", "600"]) == 2
    err = capsys.readouterr().err
    assert f"--resume {run}: {run}/METS-v1.zip is not a saved model" in err and "Traceback" not in err


def test_the_log_names_the_config_file_and_the_budget_rounding(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["--algo", "mappo", "-f", "logs", "-n", "400", "--eval-freq", "-1", *TINY]) == 0
    out = capsys.readouterr().out
    named = [line for line in out.splitlines() if line.startswith("Loading hyperparameters from: ")]
    assert len(named) == 1 and named[0].endswith(os.path.join("zoo_configs", "mappo.yml")), named
    assert "sb3_mets_conf_" not in out  # no temporary copy of the config
    notes = [line for line in out.splitlines() if line.startswith("Budget: -n 400 agent-steps")]
    assert len(notes) == 1 and "training runs 600 agent-steps" in notes[0]
    (tmp_path / "mine.yml").write_text(
        "default:\n  n_timesteps: 300\n  policy: MAPPOPolicy\n  n_envs: 2\n  n_steps: 50\n  batch_size: 300\n"
    )
    assert main(["--algo", "mappo", "-f", "logs", "-conf", "mine.yml", "--eval-freq", "-1"]) == 0
    assert "Loading hyperparameters from: mine.yml" in capsys.readouterr().out


def test_enjoy_says_that_its_gif_draws_the_first_episode():
    from sb3_mets.enjoy import build_parser

    (gif,) = [a for a in build_parser()._actions if "--gif" in a.option_strings]
    assert "first episode" in gif.help and "not drawn" in gif.help
    usage = (Path(__file__).resolve().parents[1] / "docs" / "usage.md").read_text()
    assert "`--gif` draws the first episode" in usage
