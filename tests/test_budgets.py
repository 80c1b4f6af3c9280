"""What a budget -n becomes: the training log says when SB3's whole collections go past it."""

from __future__ import annotations

import pytest

from sb3_mets.algos import ALGO_ENV_KWARGS, ALGOS
from sb3_mets.envs import build_vec_env
from sb3_mets.runs.training.checks import budget_overshoot


def _venv(algo):
    return build_vec_env(2, seed=0, max_steps=15, agent_id=True, **ALGO_ENV_KWARGS[algo])  # 6 slots


@pytest.mark.parametrize(
    ("algo", "kwargs", "steps", "done"),
    [
        ("mappo", dict(n_steps=50, batch_size=300, n_epochs=1), 1000, 1200),  # rollouts of 50 x 6 = 300
        ("qmix", dict(train_freq=4, learning_starts=60, batch_size=16, buffer_size=600), 100, 120),  # 4 x 6 = 24
    ],
)
def test_the_overshoot_line_says_what_learn_does(algo, kwargs, steps, done):
    model = ALGOS[algo]("MultiInputPolicy", _venv(algo), seed=0, **kwargs)
    line = budget_overshoot(model, steps, n_uavs=3)
    extra = done - steps
    assert line is not None
    assert f"-n {steps} agent-steps ({steps / 3:g} env steps)" in line
    assert f"training runs {done} agent-steps ({done / 3:g} env steps), {extra} agent-steps ({extra / 3:g} env steps)" in line
    model.learn(steps)
    assert model.num_timesteps == done  # what the line announced


def test_no_line_for_a_budget_of_whole_collections():
    model = ALGOS["mappo"]("MAPPOPolicy", _venv("mappo"), seed=0, n_steps=50, batch_size=300, n_epochs=1)
    assert budget_overshoot(model, 600, n_uavs=3) is None
    assert budget_overshoot(model, 0, n_uavs=3) is None
    qmix = ALGOS["qmix"]("MultiInputPolicy", _venv("qmix"), seed=0, train_freq=(1, "episode"), buffer_size=600)
    assert budget_overshoot(qmix, 100, n_uavs=3) is None  # episodes: their length decides, no line to promise


def test_a_resumed_run_is_told_what_is_left_of_its_budget():
    model = ALGOS["mappo"]("MAPPOPolicy", _venv("mappo"), seed=0, n_steps=50, batch_size=300, n_epochs=1)
    line = budget_overshoot(model, 1000, n_uavs=3, already=500)
    assert line is not None and "what is left of -n 1500 after 500 (resumed) agent-steps" in line
