"""The independent PPO baselines (ippo, ippo_lstm, ippo_masked) through the CLIs, and MAPPO's known-obstacle masks."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from sb3_mets.envs import build_vec_env

#: one pytest-xdist worker runs this module (with --dist loadgroup), so its module fixture is built once
pytestmark = pytest.mark.xdist_group("test_ippo")

IPPOS = ["ippo", "ippo_lstm", "ippo_masked"]
ZOO_CONFIGS = Path(__file__).resolve().parents[1] / "zoo_configs"
#: 2 env copies x 3 UAVs = 6 slots; a rollout is 50 x 6 = 300 agent-steps
TINY = ["--eval-episodes", "2", "--seed", "3", "-f", "logs", "-params", "n_envs:2", "n_steps:50", "batch_size:150"]
TINY += ["n_epochs:1"]


def _data(path) -> dict:
    with zipfile.ZipFile(path) as archive:
        return json.loads(archive.read("data"))


@pytest.fixture(scope="module", params=IPPOS)
def run(request, tmp_path_factory):
    """A tiny training of each algorithm through ``sb3_mets.train``'s main, in a folder of its own."""
    from sb3_mets import train

    cwd = tmp_path_factory.mktemp(request.param)
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(cwd)
        assert train.main(["--algo", request.param, "-n", "600", "--eval-freq", "300", "--final-eval", "2", *TINY]) == 0
    return request.param, cwd, cwd / "logs" / request.param / "METS-v1_1"


def test_train_saves_evaluates_and_records_the_model(run, capsys):
    algo, _, folder = run
    for name in ("METS-v1.zip", "best_model.zip", "evaluations.npz", "monitor.csv", "progress.csv", "METS-v1/config.yml"):
        assert (folder / name).is_file(), name
    assert np.load(folder / "evaluations.npz")["timesteps"].tolist() == [300, 600]
    for name in ("METS-v1.zip", "best_model.zip"):  # what made it, the env id and the scenario, in every zip
        data = _data(folder / name)
        assert data["sb3_mets_algo"] == algo and data["env_id"] == "METS-v1"
        assert data["env_config"]["obs_type"] == "flat" and data["env_config"]["agent_id"] is True
    from sb3_mets.algos import ALGOS

    model = ALGOS[algo].load(folder / "METS-v1.zip", device="cpu")
    assert type(model).__name__ == {"ippo": "PPO", "ippo_lstm": "RecurrentPPO", "ippo_masked": "MaskablePPO"}[algo]
    config = yaml.safe_load((ZOO_CONFIGS / f"{algo}.yml").read_text())["METS-v1"]
    assert model.lr_schedule(1.0) == config["learning_rate"] and model.gamma == 0.99  # the zoo config's (Table 1: γ)
    assert model.ent_coef == config["ent_coef"] and model.gae_lambda == config["gae_lambda"]


def test_resume_goes_on_to_the_new_budget(run):
    from sb3_mets import train
    from sb3_mets.algos import ALGOS

    algo, cwd, folder = run
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(cwd)
        assert train.main(["--resume", str(folder.relative_to(cwd)), "-n", "1200"]) == 0
    assert np.load(folder / "evaluations.npz")["timesteps"].tolist() == [300, 600, 900, 1200]
    assert ALGOS[algo].load(folder / "METS-v1.zip", device="cpu").num_timesteps == 1200


def test_enjoy_and_evaluate(run, capsys):
    from sb3_mets import enjoy, evaluate

    algo, cwd, folder = run
    model = str(folder / "METS-v1.zip")
    assert enjoy.main(["--algo", algo, "--model", model, "--episodes", "2"]) == 0
    assert "coverage_rate" in capsys.readouterr().out
    out = str(cwd / "ev")
    assert evaluate.main(["--algo", algo, "--model", model, "--episodes", "2", "--seed", "7", "--out", out]) == 0
    with open(out + ".json") as f:
        assert json.load(f)["summary"]["length"]["mean"] == 50


def test_export(run, capsys):
    from sb3_mets import export

    algo, cwd, folder = run
    rc = export.main(["--algo", algo, "--model", str(folder / "METS-v1.zip"), "--out", str(cwd / "a.onnx"), "--check", "300"])
    if algo == "ippo_lstm":  # the recurrent actor: refused, with the reason
        err = capsys.readouterr().err
        assert rc == 2 and "the actor is recurrent" in err and "Traceback" not in err
        return
    assert rc == 0 and "agree on 100.00%" in capsys.readouterr().out
    layout = json.loads((cwd / "a.json").read_text())
    assert layout["algo"] == algo and layout["trained_with_action_masks"] == (algo == "ippo_masked")


def test_experiments_train_and_evaluate_them(tmp_path):
    from sb3_mets.algos import LABELS
    from sb3_mets.experiments.jobs import EvalJob, TrainJob

    params = ("n_envs:2", "n_steps:50", "batch_size:150", "n_epochs:1")
    job = TrainJob("ippo_masked", 1, 300, str(tmp_path), eval_freq=300, eval_episodes=1, params=params)
    assert job.run()["reused"] is False and job.is_done()
    test = EvalJob("ippo_masked", job.model_path, 1, (("max_steps", 20),), 20, 1000, str(tmp_path))
    result = test.run()
    assert result["summary"]["length"]["mean"] == 20 and LABELS["ippo_masked"]
    # other layouts of the same model: flown again into their own file; the test layouts' file is kept
    other = EvalJob("ippo_masked", job.model_path, 1, (("max_steps", 20),), 2, 2000, str(tmp_path))
    assert other.prefix != test.prefix and other.prefix.endswith("_max_steps20_2episodes_from2000")
    flown = other.run()
    assert (flown["episodes"], flown["seed"], len(flown["per_episode"])) == (2, 2000, 2)
    assert [e["seed"] for e in flown["per_episode"]] == [2000, 2001]
    assert test.run() == result


def test_every_random_draw_is_seeded_on_both_vec_env_kinds():
    from stable_baselines3 import PPO

    for kind in ("native", "supersuit"):
        params = []
        for _ in range(2):
            venv = build_vec_env(1, vec_env=kind, agent_id=True, max_steps=10)
            model = PPO("MlpPolicy", venv, n_steps=20, batch_size=30, n_epochs=1, seed=5).learn(60)
            params.append(np.concatenate([p.detach().numpy().ravel() for p in model.policy.parameters()]))
        assert np.array_equal(params[0], params[1]), kind


# ---------------------------------------------------------------------------------------------- masks in flight
class MaskSpy:
    """A policy that records the masks it is given and the moves it takes (the wrapped policy's)."""

    def __init__(self, policy) -> None:
        self.policy, self.masked_moves, self.decisions, self.constrained = policy, 0, 0, 0

    def __getattr__(self, name):
        return getattr(self.policy, name)

    def predict(self, observation, state=None, episode_start=None, deterministic=False, action_masks=None):
        assert action_masks is not None, "evaluation passed no action masks"
        actions, state = self.policy.predict(observation, state, episode_start, deterministic, action_masks=action_masks)
        masks = np.asarray(action_masks, dtype=bool)
        self.masked_moves += int((~masks[np.arange(len(actions)), actions]).sum())
        self.decisions += len(actions)
        self.constrained += int((~masks).any(axis=1).sum())
        return actions, state


def test_maskable_ppo_evaluation_never_takes_a_masked_move():
    from sb3_contrib import MaskablePPO

    from sb3_mets.runs.evaluation.flights import evaluate_team

    venv = build_vec_env(2, seed=3, n_obstacles=60, max_steps=20, agent_id=True)
    model = MaskablePPO("MlpPolicy", venv, n_steps=20, batch_size=60, n_epochs=1, seed=1)
    spy = MaskSpy(model)
    evaluate_team(spy, venv, 4, 3, deterministic=False, seed=11)
    assert spy.constrained > 20 and spy.masked_moves == 0


def _mappo(mask: bool | None, seed: int = 1):
    from sb3_mets.mappo import MAPPO

    venv = build_vec_env(2, seed=3, obs_type="dict", agent_id=True, n_obstacles=60, max_steps=20)
    kwargs = {} if mask is None else {"mask_known_obstacles": mask}
    return MAPPO("MAPPOPolicy", venv, n_steps=20, batch_size=60, n_epochs=2, seed=seed, **kwargs)


class RolloutMasks:
    """Counts the rollout moves that the env's masks forbid (the masks read before each step)."""

    def __init__(self) -> None:
        from stable_baselines3.common.callbacks import BaseCallback

        outer = self

        class Check(BaseCallback):
            def _on_step(self) -> bool:
                env = self.locals["env"]
                actions = self.locals["actions"].reshape(-1)
                masks = outer.before
                outer.masked_moves += int((~masks[np.arange(len(actions)), actions]).sum())
                outer.constrained += int((~masks).any(axis=1).sum())
                outer.before = np.stack(env.env_method("action_masks"))
                return True

            def _on_rollout_start(self) -> None:
                outer.before = np.stack(self.training_env.env_method("action_masks"))

        self.callback, self.masked_moves, self.constrained, self.before = Check(), 0, 0, None


def test_mask_known_obstacles_is_off_by_default():
    model = _mappo(None)
    assert model.mask_known_obstacles is False and "action_mask" not in model.rollout_buffer.observations
    check = RolloutMasks()
    model.learn(240, callback=check.callback)
    assert check.masked_moves > 0  # unmasked: the paper's rows take moves next to known obstacles


def test_mask_known_obstacles_mappo_never_takes_a_masked_move(tmp_path):
    import torch as th

    from sb3_mets.mappo import MAPPO
    from sb3_mets.runs.evaluation.flights import evaluate_team

    model = _mappo(True)
    check = RolloutMasks()
    model.learn(240, callback=check.callback)
    assert check.constrained > 20 and check.masked_moves == 0  # rollouts
    # training scores the moves over the allowed ones: the rollout's log-probabilities are the masked ones
    buffer = model.rollout_buffer
    batch = next(buffer.get_chunks(None, chunked=False))
    masks = batch.action_masks.flatten(0, 2)
    log_prob, entropy = model.policy.evaluate_actions(batch.obs.flatten(0, 2), batch.actions.long().flatten(), masks)
    unmasked, _ = model.policy.evaluate_actions(batch.obs.flatten(0, 2), batch.actions.long().flatten())
    constrained = ~masks.bool().all(dim=1)
    assert constrained.any() and (log_prob[constrained] > unmasked[constrained]).all()  # mass moved to allowed moves
    probs = model.policy.action_distribution(batch.obs.flatten(0, 2), masks).distribution.probs.detach()
    assert float(probs[~masks.bool()].max()) == 0.0 and bool(th.isfinite(entropy).all())
    # saved and loaded, it keeps the option; evaluation (and so enjoy) passes the env's masks to its predict
    model.save(tmp_path / "masked.zip")
    loaded = MAPPO.load(tmp_path / "masked.zip", device="cpu")
    assert loaded.mask_known_obstacles is True
    spy = MaskSpy(loaded)
    venv = build_vec_env(2, seed=9, obs_type="dict", agent_id=True, n_obstacles=60, max_steps=20)
    evaluate_team(spy, venv, 4, 3, deterministic=False, seed=21)
    assert spy.constrained > 20 and spy.masked_moves == 0


@pytest.mark.slow
def test_sb3_contrib_is_not_imported_by_import_sb3_mets():
    code = "import sys, sb3_mets, sb3_mets.envs; print('torch' in sys.modules, 'sb3_contrib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]


# ------------------------------------------------------------------------------------ the LSTM's sequence pass
def test_lstm_over_sequences_is_sb3_contribs_pass():
    """One LSTM call over the minibatch's sequences gives sb3-contrib's step-by-step outputs to the bit and its
    gradients up to rounding, where episodes start at sequence starts only (as the rollout buffer cuts them);
    with a start inside a sequence it takes sb3-contrib's own way, one call per step."""
    import torch as th
    from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy

    from sb3_mets.ippo import lstm_over_sequences

    th.manual_seed(0)
    lstm = th.nn.LSTM(12, 8)
    calls = []
    lstm.register_forward_hook(lambda *_: calls.append(1))
    n_seq, length = 6, 7
    states = (th.randn(1, n_seq, 8), th.randn(1, n_seq, 8))
    for inside, fast_calls in ((False, 1), (True, length)):
        starts = th.zeros(n_seq, length)
        starts[::2, 0] = 1.0  # half the sequences start an episode: their states are reset
        if inside:
            starts[1, 3] = 1.0
        results = []
        for process in (RecurrentActorCriticPolicy._process_sequence, lstm_over_sequences):
            x = th.randn(n_seq * length, 12, generator=th.Generator().manual_seed(1)).requires_grad_(True)
            lstm.zero_grad()
            calls.clear()
            out, (h, c) = process(x, states, starts.flatten(), lstm)
            (out.square().sum() + h.sum()).backward()
            results.append((out.detach(), h.detach(), x.grad, [p.grad.clone() for p in lstm.parameters()]))
        assert len(calls) == fast_calls, inside
        (out0, h0, gx0, gw0), (out1, h1, gx1, gw1) = results
        assert th.equal(out0, out1) and th.equal(h0, h1), inside
        assert th.allclose(gx0, gx1, atol=1e-6)
        for a, b in zip(gw0, gw1, strict=True):
            assert th.allclose(a, b, atol=1e-5)


def test_ippo_lstm_trains_as_sb3_contribs_recurrent_ppo():
    """``ippo_lstm``'s RecurrentPPO ends a seeded training with sb3-contrib's own parameters, up to rounding."""
    import sb3_contrib
    import torch as th

    from sb3_mets.ippo import IPPO_VARIANTS, MlpLstmPolicy

    def flat(model):
        return th.cat([p.detach().ravel().clone() for p in model.policy.parameters()])

    kwargs = dict(n_steps=50, batch_size=150, n_epochs=2, seed=5, policy_kwargs=dict(lstm_hidden_size=16))
    trained = []
    for cls in (sb3_contrib.RecurrentPPO, IPPO_VARIANTS["ippo_lstm"]):
        model = cls("MlpLstmPolicy", build_vec_env(1, agent_id=True, max_steps=20), **kwargs)
        start = flat(model)
        trained.append(flat(model.learn(300)))
        assert not th.equal(start, trained[-1])  # it learnt something
    assert isinstance(model.policy, MlpLstmPolicy)
    assert (trained[0] - trained[1]).abs().max() < 1e-4
