"""Every key of the RL Zoo that a config or ``-params`` may set is applied as rl_zoo3 applies it, or refused before
training in one line that names it and the keys allowed."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from sb3_mets.runs.training.checks import UNSUPPORTED_ZOO_KEYS, ZOO_KEYS

TINY = ["--algo", "mappo", "-n", "600", "--seed", "3", "-f", "logs", "--eval-freq", "-1"]
TINY_PARAMS = ["n_envs:2", "n_steps:50", "batch_size:300", "n_epochs:1"]

#: the keys each test below covers (a new Zoo key needs a test here)
APPLIED = {"n_timesteps", "n_envs", "policy", "env_kwargs", "eval_env_kwargs", "policy_kwargs", "callback"}


def test_every_zoo_key_is_applied_or_refused():
    assert ZOO_KEYS == APPLIED | set(UNSUPPORTED_ZOO_KEYS)


@pytest.mark.parametrize(
    "item",
    [
        "normalize:True",
        "normalize:dict(norm_obs=True,norm_reward=False)",
        "normalize_kwargs:dict(norm_obs=False)",
        "frame_stack:4",
        "env_wrapper:gymnasium.wrappers.TimeLimit",
        "vec_env_wrapper:stable_baselines3.common.vec_env.VecNormalize",
    ],
)
def test_an_unsupported_key_is_refused_before_training(run_cli, tmp_path, item):
    key = item.split(":")[0]
    code, out, err = run_cli("sb3_mets.train", *TINY, "-params", *TINY_PARAMS, item)
    assert code == 2 and "Traceback" not in err
    (line,) = err.strip().splitlines()
    assert line.startswith(f"error: {key}: ") and "is not supported" in line
    assert "allowed Zoo keys: " in line and "n_envs" in line and f"{key} only as false" in line
    assert not (tmp_path / "logs").exists() or not any((tmp_path / "logs").rglob("*.zip"))
    assert "Training" not in out


def _model(tmp_path):
    from sb3_mets import MAPPO

    return MAPPO.load(tmp_path / "logs" / "mappo" / "METS-v1_1" / "METS-v1.zip", device="cpu")


def test_unsupported_keys_that_are_off_train(run_cli, tmp_path):
    params = [*TINY_PARAMS, "normalize:False", "frame_stack:0", "env_wrapper:None", "vec_env_wrapper:None"]
    code, _, err = run_cli("sb3_mets.train", *TINY, "-params", *params)
    assert code == 0, err[-2000:]
    assert not (tmp_path / "logs" / "mappo" / "METS-v1_1" / "METS-v1" / "vecnormalize.pkl").exists()
    assert _model(tmp_path).num_timesteps == 600


def test_policy_kwargs_given_as_a_string_are_read(run_cli, tmp_path):
    code, _, err = run_cli("sb3_mets.train", *TINY, "-params", *TINY_PARAMS, "policy_kwargs:dict(net_arch=[32])")
    assert code == 0, err[-2000:]
    assert _model(tmp_path).policy.net_arch == [32]


def test_a_configs_eval_env_kwargs_set_the_evaluation_scenario(run_cli, tmp_path):
    config = {
        "METS-v1": {
            "n_timesteps": 600,
            "policy": "MAPPOPolicy",
            "n_envs": 2,
            "n_steps": 50,
            "batch_size": 300,
            "n_epochs": 1,
            "env_kwargs": {"max_steps": 20},
            "eval_env_kwargs": {"max_steps": 7},
        }
    }
    (tmp_path / "conf.yml").write_text(yaml.safe_dump(config))
    args = ["--algo", "mappo", "--seed", "3", "-f", "logs", "--eval-freq", "600", "--eval-episodes", "2", "-conf", "conf.yml"]
    code, _, err = run_cli("sb3_mets.train", *args)
    assert code == 0, err[-2000:]
    run = tmp_path / "logs" / "mappo" / "METS-v1_1"
    assert np.load(run / "evaluations.npz")["ep_lengths"].tolist() == [[7, 7]]
    monitor = (run / "monitor.csv").read_text().splitlines()[2:]
    assert monitor and all(row.split(",")[1] == str(20 * 3) for row in monitor)  # training: 20 steps x 3 UAVs


def test_eval_env_kwargs_on_the_command_line_go_over_the_configs(run_cli, tmp_path):
    args = [*TINY[:-1], "600", "--eval-episodes", "1", "--eval-env-kwargs", "max_steps:9"]
    code, _, err = run_cli("sb3_mets.train", *args, "-params", *TINY_PARAMS, "eval_env_kwargs:dict(max_steps=7)")
    assert code == 0, err[-2000:]
    assert np.load(tmp_path / "logs" / "mappo" / "METS-v1_1" / "evaluations.npz")["ep_lengths"].tolist() == [[9]]


CALLBACK = '''
from stable_baselines3.common.callbacks import BaseCallback


class CountSteps(BaseCallback):
    """Writes how many VecEnv steps it saw to steps.txt at the end of the training."""

    def _on_step(self):
        return True

    def _on_training_end(self):
        with open("steps.txt", "w") as f:
            f.write(str(self.n_calls))
'''


def test_a_callback_named_in_the_config_runs(run_cli, tmp_path, monkeypatch):
    (tmp_path / "zoo_key_callbacks.py").write_text(CALLBACK)
    monkeypatch.syspath_prepend(str(tmp_path))
    code, _, err = run_cli("sb3_mets.train", *TINY, "-params", *TINY_PARAMS, "callback:zoo_key_callbacks.CountSteps")
    assert code == 0, err[-2000:]
    assert (tmp_path / "steps.txt").read_text() == str(600 // 6)  # 600 agent-steps of 6 slots


def test_a_bad_hyperparameter_value_is_one_line(run_cli, tmp_path):
    code, _, err = run_cli("sb3_mets.train", *TINY, "-params", *TINY_PARAMS, "n_epochs:0")
    assert code == 2 and "Traceback" not in err
    (line,) = err.strip().splitlines()
    assert line.startswith("error: MAPPO: n_epochs=0 must be >= 1") and line.endswith("mappo.yml or -params)")


def test_a_bug_during_training_shows_its_traceback(run_cli, monkeypatch):
    from sb3_mets.exp_manager import METSExperimentManager

    def broken(self, model):
        raise ValueError("a bug in the project")

    monkeypatch.setattr(METSExperimentManager, "learn", broken)
    with pytest.raises(ValueError, match="a bug in the project"):
        run_cli("sb3_mets.train", *TINY, "-params", *TINY_PARAMS)
