"""The baseline learners (IQL, QMIX, MADDPG, MATD3) and the planners (docs/environment.md, "Learners")."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv

from sb3_mets.algos import ALGO_ENV_KWARGS, BASELINES
from sb3_mets.common.buffers.joint import JointReplayBuffer
from sb3_mets.envs import build_vec_env
from sb3_mets.heuristics import GreedyEntropy, Lawnmower
from sb3_mets.maddpg import gumbel_softmax_actions
from sb3_mets.qmix import QMixer

SMALL = dict(buffer_size=400, learning_starts=120, batch_size=32, target_update_interval=5)


def _venv(algo, copies=2, seed=0, **kw):
    return build_vec_env(copies, seed=seed, max_steps=15, agent_id=True, **{**ALGO_ENV_KWARGS[algo], **kw})


# ---------------------------------------------------------------------------- each learner
@pytest.mark.slow
@pytest.mark.parametrize("algo", sorted(BASELINES))
def test_learn_save_load_in_a_fresh_process(algo, tmp_path):
    model = BASELINES[algo]("MultiInputPolicy" if algo != "iql" else "MlpPolicy", _venv(algo), seed=3, **SMALL)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(600)
    assert model.num_timesteps == 600 and model._n_updates > 0
    assert any(not th.equal(a, b) for a, b in zip(before, model.policy.parameters()))  # train() updated them
    path = tmp_path / "model.zip"
    model.save(path)
    obs = _venv(algo, copies=3, seed=7).reset()
    np.save(tmp_path / "obs.npy", obs["obs"] if isinstance(obs, dict) else obs)
    expected = model.predict(obs, deterministic=True)[0]
    code = (
        "import json, sys, numpy as np\n"
        "from sb3_mets.algos import ALGOS\n"
        f"m = ALGOS[{algo!r}].load({str(path)!r}, device='cpu')\n"
        f"obs = np.load({str(tmp_path / 'obs.npy')!r})\n"
        "print(json.dumps(m.predict(obs, deterministic=True)[0].tolist()))\n"
        "print(json.dumps([m.n_agents, m.env_config['agent_id'], m.num_timesteps]))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stdout.strip().splitlines()
    assert json.loads(lines[0]) == expected.tolist()
    assert json.loads(lines[1]) == [3, True, 600]


@pytest.mark.parametrize("algo", sorted(BASELINES))
def test_training_is_reproducible(algo):
    def run():
        model = BASELINES[algo](env=_venv(algo, seed=5), seed=11, **SMALL)
        model.learn(450)
        return [p.detach().clone() for p in model.policy.parameters()]

    assert all(th.equal(a, b) for a, b in zip(run(), run()))


def test_exploration_is_per_slot_and_anneals():
    model = BASELINES["qmix"](env=_venv("qmix", copies=8), seed=0, exploration_fraction=0.5, **SMALL)
    obs = model.env.reset()
    greedy = model.predict(obs, deterministic=True)[0]
    model.exploration_rate = 0.5
    mixed = np.stack([model.predict(obs, deterministic=False)[0] for _ in range(200)])
    changed = (mixed != greedy).mean(axis=0)  # each slot explores on its own coin (8/9 of 0.5 changes)
    assert np.all((changed > 0.3) & (changed < 0.6))
    differs = mixed != greedy
    assert (differs.any(axis=1) & ~differs.all(axis=1)).mean() > 0.95  # some slots, not the whole team at once
    model.learn(600)
    assert model.exploration_rate == pytest.approx(model.exploration_final_eps)


# ---------------------------------------------------------------------------- QMIX and MADDPG pieces
def test_qmix_mixer_is_monotonic():
    th.manual_seed(0)
    mixer = QMixer(n_agents=3, state_shape=(6, 5, 5))
    for _ in range(5):
        qs = (th.randn(64, 3) * 10).requires_grad_(True)
        q_tot = mixer(qs, th.rand(64, 6, 5, 5))
        (grad,) = th.autograd.grad(q_tot.sum(), qs)
        assert (grad >= 0).all() and (grad > 0).any()
        for p in mixer.parameters():  # random weights, not just the initial ones
            p.data.normal_()


def test_gumbel_softmax_actor_gives_one_hot_actions_with_gradients():
    th.manual_seed(0)
    logits = th.randn(32, 3, 9, requires_grad=True)
    actions = gumbel_softmax_actions(logits)
    assert th.equal(actions.sum(-1), th.ones(32, 3)) and set(actions.unique().tolist()) == {0.0, 1.0}
    (actions * th.randn(9)).sum().backward()
    assert logits.grad is not None and logits.grad.abs().sum() > 0
    # the samples follow softmax(logits)
    fixed = th.tensor([2.0, 0.0, -1.0] + [-9.0] * 6)
    freq = gumbel_softmax_actions(fixed.expand(20000, 9)).mean(0)
    assert th.allclose(freq, th.softmax(fixed, -1), atol=0.02)


def test_matd3_has_twin_critics_and_delayed_actor():
    small = {k: v for k, v in SMALL.items() if k != "target_update_interval"}
    model = BASELINES["matd3"](env=_venv("matd3"), seed=0, **small)
    assert len(model.policy.critics) == 2 and model.policy_delay == 2 and model.target_update_interval == 2
    actor = [p.detach().clone() for p in model.policy.actor.parameters()]
    model.learn(model.learning_starts + 6)  # one update: a critic step, no actor step yet
    assert model._n_updates == 1
    assert all(th.equal(a, b) for a, b in zip(actor, model.policy.actor.parameters()))
    model.learn(6, reset_num_timesteps=False)
    assert model._n_updates == 2
    assert any(not th.equal(a, b) for a, b in zip(actor, model.policy.actor.parameters()))


# ---------------------------------------------------------------------------- joint regrouping
class CraftedVecEnv(VecEnv):
    """3 copies of 2 UAVs. Slot observations name their (copy, agent, step); copy 1 ends every 3 steps with a
    terminal observation that says so; rewards are 10 * copy + step."""

    def __init__(self):
        obs = spaces.Dict({"obs": spaces.Box(-1e3, 1e3, (4,)), "state": spaces.Box(-1e3, 1e3, (7, 2, 2))})
        super().__init__(6, obs, spaces.Discrete(9))
        self.k, self.sent = 0, []

    def _obs(self, k):
        slots = np.arange(6)
        o = np.stack([slots // 2, slots % 2, np.full(6, k), np.zeros(6)], axis=1).astype(np.float32)
        state = np.broadcast_to((100.0 * k + slots // 2).astype(np.float32)[:, None, None, None], (6, 7, 2, 2)).copy()
        return {"obs": o, "state": state}

    def reset(self):
        self.k = 0
        return self._obs(0)

    def step_async(self, actions):
        self.sent.append(np.array(actions))

    def step_wait(self):
        self.k += 1
        obs = self._obs(self.k)
        infos = [{} for _ in range(6)]
        dones = np.zeros(6, dtype=bool)
        if self.k % 3 == 0:
            dones[2:4] = True
            for s in (2, 3):
                terminal = {key: v[s].copy() for key, v in obs.items()}
                terminal["obs"][3] = -1.0  # marks the terminal observation
                infos[s] = {"terminal_observation": terminal, "TimeLimit.truncated": True}
            obs["obs"][2:4, 2] = 0.0  # copy 1 restarts
        rewards = (10.0 * (np.arange(6) // 2) + self.k).astype(np.float32)
        return obs, rewards, dones, infos

    def close(self):
        pass

    def get_attr(self, attr_name, indices=None):
        if attr_name == "render_mode":  # SB3's VecEnv asks, and warns without an answer
            return [None] * 6
        raise AttributeError(attr_name)

    def set_attr(self, attr_name, value, indices=None):
        pass

    def env_method(self, method_name, *args, indices=None, **kwargs):
        return [None] * 6

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * 6


def test_joint_replay_regroups_each_copys_uavs():
    env = CraftedVecEnv()
    model = BASELINES["qmix"](env=env, n_agents=2, buffer_size=60, learning_starts=10_000, seed=0)
    model.learn(6 * 7)  # 7 VecEnv steps, no training
    buf: JointReplayBuffer = model.replay_buffer
    assert buf.pos == 7 and buf.obs.shape[1:3] == (3, 2)
    for t in range(7):
        for b in range(3):
            assert buf.obs[t, b, :, 0].tolist() == [b, b] and buf.obs[t, b, :, 1].tolist() == [0, 1]
            assert buf.states[t, b].flat[0] == 100 * t + b  # slot 0's state of the copy
            assert buf.rewards[t, b] == 10 * b + t + 1  # the team reward
            assert buf.actions[t, b].tolist() == env.sent[t][2 * b : 2 * b + 2].tolist()
    t = np.repeat(np.arange(7), 3)
    b = np.tile(np.arange(3), 7)
    s = buf._get_samples((t, b))
    nxt = s.next_observations.numpy()
    ended = np.array([bi == 1 and (ti + 1) % 3 == 0 for ti, bi in zip(t, b)], dtype=np.float32)
    # QMIX values the state, which holds the time left: a time-limit end is terminal for it (docs/algorithms.md)
    assert np.array_equal(s.dones.numpy(), ended)
    for i in range(21):
        ti, bi = int(t[i]), int(b[i])
        assert nxt[i, 0, 2] == ti + 1  # the next step's observation, of the same copy
        ends = bi == 1 and (ti + 1) % 3 == 0
        assert nxt[i, 0, 3] == (-1.0 if ends else 0.0)  # the terminal observation, not the reset one
        assert s.next_states[i].flatten()[0] == 100 * (ti + 1) + bi
    bootstrapped = BASELINES["qmix"](
        env=CraftedVecEnv(), n_agents=2, buffer_size=60, learning_starts=10_000, seed=0, bootstrap_time_limit=True
    )
    bootstrapped.learn(6 * 7)
    assert bootstrapped.replay_buffer._get_samples((t, b)).dones.sum() == 0  # SB3's convention: a truncation


def test_joint_replay_keeps_terminal_observations_when_it_wraps():
    env = CraftedVecEnv()
    model = BASELINES["qmix"](env=env, n_agents=2, buffer_size=12, learning_starts=10_000, seed=0)  # 4 rows
    model.learn(6 * 11)
    buf = model.replay_buffer
    assert buf.full and len(buf._terminal) <= 3 * 4
    for _ in range(20):
        s = buf.sample(16)
        k_now, k_next = s.observations[:, 0, 2], s.next_observations[:, 0, 2]
        restarted = k_now == 0  # after a reset of copy 1 the step count is 0 again, otherwise k + 1 follows k
        assert th.all((k_next == k_now + 1) | restarted & (s.next_observations[:, 0, 3] == 0))


def test_joint_learners_refuse_a_flat_env_and_bad_values():
    with pytest.raises(ValueError, match="obs_type='dict'"):
        BASELINES["qmix"](env=build_vec_env(1, seed=0), seed=0)
    with pytest.raises(ValueError, match="batch_size=0 must be >= 1"):
        BASELINES["iql"](env=build_vec_env(1, seed=0), batch_size=0)
    with pytest.raises(ValueError, match="policy_delay=0"):
        BASELINES["matd3"](env=_venv("matd3"), policy_delay=0)
    with pytest.raises(ValueError, match="td_loss='l1' is not supported; allowed: 'mse', 'huber'"):
        BASELINES["qmix"](env=_venv("qmix"), td_loss="l1")


def test_qmix_td_loss_is_the_one_asked():
    # with a delta far below the TD errors the Huber loss is delta * (|error| - delta / 2): not the MSE
    losses = {}
    for td_loss in ("mse", "huber"):
        model = BASELINES["qmix"](env=_venv("qmix"), seed=0, td_loss=td_loss, huber_delta=1e-3, **SMALL)
        model.learn(200)
        samples = model.replay_buffer.sample(32)
        with th.no_grad():
            policy = model.policy
            next_q = policy.next_values(samples.next_observations, True)
            targets = samples.rewards + model.gamma * (1 - samples.dones) * policy.q_tot(next_q, samples.next_states, True)
            chosen = policy.q_values(samples.observations).gather(-1, samples.actions.unsqueeze(-1)).squeeze(-1)
            error = policy.q_tot(chosen, samples.states) - targets
        original = model._clip_and_step
        model._clip_and_step = lambda opt, loss, params, k=td_loss, e=error: losses.__setitem__(k, (loss.item(), e))
        th.manual_seed(0)
        model._train_step(samples)
        model._clip_and_step = original
    mse, mse_error = losses["mse"]
    huber, huber_error = losses["huber"]
    assert mse == pytest.approx(float((mse_error**2).mean()), rel=1e-5)
    assert huber == pytest.approx(float((1e-3 * (huber_error.abs() - 5e-4)).mean()), rel=1e-4)


# ---------------------------------------------------------------------------- the CLI
@pytest.mark.slow
@pytest.mark.parametrize("algo", sorted(BASELINES))
def test_train_cli_end_to_end(algo, tmp_path):
    args = ["-n", "900", "--seed", "2", "-f", "logs", "--eval-freq", "450", "--eval-episodes", "2"]
    params = ["-params", "n_envs:2", "learning_starts:300", "buffer_size:500", "batch_size:32"]
    proc = subprocess.run(
        [sys.executable, "-m", "sb3_mets.train", "--algo", algo, "--env", "METS-v1", *args, *params, "--final-eval", "1"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    run = tmp_path / "logs" / algo / "METS-v1_1"
    for name in ("METS-v1.zip", "best_model.zip", "evaluations.npz", "progress.csv", "METS-v1/config.yml"):
        assert (run / name).is_file(), name
    assert "coverage_rate" in proc.stdout and "final evaluation" in proc.stdout
    evals = np.load(run / "evaluations.npz")
    assert evals["timesteps"].tolist() == [450, 900] and "coverage_rate" in evals.files
    enjoy = subprocess.run(
        [sys.executable, "-m", "sb3_mets.enjoy", "--algo", algo, "-f", "logs", "--episodes", "1", "--no-render"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
    )
    assert enjoy.returncode == 0 and "coverage_rate" in enjoy.stdout, enjoy.stderr[-2000:]


# ---------------------------------------------------------------------------- planners
def test_lawnmower_covers_an_obstacle_free_default_map_in_50_steps():
    venv = build_vec_env(4, seed=300, n_obstacles=0)
    planner = Lawnmower(venv)
    obs = venv.reset()
    for _ in range(50):
        obs, _, dones, infos = venv.step(planner.predict(obs, deterministic=True)[0])
    assert dones.all()
    assert all(infos[s]["coverage_rate"] >= 0.95 for s in range(0, 12, 3))


def test_greedy_entropy_keeps_d_safe_from_known_obstacles():
    from sb3_mets.envs.core import ACTION_DELTAS

    copies, n = 6, 12
    venv = build_vec_env(copies, seed=21, n_obstacles=12, grid_size=(n, n), max_steps=60)
    config, core, planner = venv.config, venv.core, GreedyEntropy(venv)
    obs, checked = venv.reset(), 0
    for _ in range(120):
        actions, _ = planner.predict(obs)
        acts = actions.reshape(copies, config.n_uavs)
        for i in range(copies):
            known = np.argwhere(core.obstacles.known[i, : n * n].reshape(n, n))
            if not len(known):
                continue
            for u in range(config.n_uavs):
                dest = np.clip(core.uav_xy[i, u] + ACTION_DELTAS, 0, n - 1)
                dist = np.sqrt(((dest[:, None, :] - known[None]) ** 2).sum(-1)).min(axis=1)
                safe = dist > config.d_safe
                if safe.any():
                    checked += 1
                    assert safe[acts[i, u]], (i, u, core.uav_xy[i, u], acts[i, u])
        obs, _, _, _ = venv.step(actions)
    assert checked > 100


def test_reward_scale_is_what_the_learner_sees():
    seen = []
    model = BASELINES["iql"](env=_venv("iql"), seed=0, reward_scale=0.5, **SMALL)
    original = model._train_step
    model._train_step = lambda samples: (seen.append(samples.rewards.clone()), original(samples))[1]
    model.learn(300)
    stored = model.replay_buffer.rewards[: model.replay_buffer.pos]
    assert seen and all(set((2 * r).numpy().round(5)) <= set(stored.ravel().round(5)) for r in seen)
