"""The learners' losses against hand computations: tiny inputs, the expected value written out with NumPy in the
test, compared with what the code computes (MAPPO's Eq. 17 and Eq. 20, its whole-rollout advantage
normalization, target-KL stop and time-limit bootstrap; IQL's TD target; MADDPG's actor loss)."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.callbacks import CallbackList

from sb3_mets.algos import ALGO_ENV_KWARGS, BASELINES
from sb3_mets.common.buffers.rollout import ChunkedDictRolloutBuffer
from sb3_mets.common.nets.team_state import team_state
from sb3_mets.envs import build_vec_env
from sb3_mets.mappo import MAPPO
from sb3_mets.mappo.mappo import actor_loss, approx_kl, critic_loss


def _t(values) -> th.Tensor:
    return th.tensor(values, dtype=th.float32)


def _huber(error: np.ndarray, delta: float) -> np.ndarray:
    return np.where(np.abs(error) <= delta, 0.5 * error**2, delta * (np.abs(error) - 0.5 * delta))


def _mappo(copies: int = 2, **kwargs) -> MAPPO:
    venv = build_vec_env(copies, seed=0, obs_type="dict", gcla=False, max_steps=15)
    return MAPPO("MAPPOPolicy", venv, seed=0, **{"n_steps": 20, "batch_size": 40, "n_epochs": 3, **kwargs})


def _collect(model: MAPPO) -> None:
    """One rollout into the model's buffer, as ``learn`` collects it."""
    model._setup_learn(model.n_steps * model.n_envs, None)
    callback = CallbackList([])
    callback.init_callback(model)
    assert model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)


# ---------------------------------------------------------------------------- MAPPO: Eq. 17
def test_actor_loss_is_eq17_clipped_surrogate_with_entropy_bonus():
    # ratios 1.5 with A > 0 (clipped to 1.2), 0.5 with A < 0 (clipped to 0.8: the pessimistic term), 1.1
    # (inside the clip range), 0.6 with A > 0 (the unclipped term is the smaller: kept)
    log_prob = np.log([0.3, 0.1, 0.22, 0.12])
    old_log_prob = np.log([0.2, 0.2, 0.2, 0.2])
    advantages = np.array([2.0, -1.0, 0.5, 3.0])
    entropy = np.array([1.2, 0.8, 1.0, 2.0])
    ratio = np.exp(log_prob - old_log_prob)
    surrogate = np.minimum(ratio * advantages, np.clip(ratio, 0.8, 1.2) * advantages)  # [2.4, -0.8, 0.55, 1.8]
    np.testing.assert_allclose(surrogate, [2.4, -0.8, 0.55, 1.8], rtol=1e-6)
    expected_policy = -surrogate.mean()
    expected = expected_policy + 0.01 * -entropy.mean()  # Eq. 17 maximised: its negative minimised

    loss, policy_loss, entropy_loss = actor_loss(
        _t(log_prob), _t(old_log_prob), _t(advantages), _t(entropy), clip_range=0.2, ent_coef=0.01
    )
    assert policy_loss.item() == pytest.approx(expected_policy, rel=1e-6)
    assert entropy_loss.item() == pytest.approx(-entropy.mean(), rel=1e-6)
    assert loss.item() == pytest.approx(expected, rel=1e-6)


# ---------------------------------------------------------------------------- MAPPO: Eq. 20
def test_critic_loss_is_eq20_huber_max_of_clipped_and_unclipped():
    values = np.array([1.0, 0.0, 2.0, -3.0])
    old_values = np.array([0.5, 0.0, 1.0, 0.0])
    returns = np.array([0.0, 1.0, 2.5, 9.0])
    eps, delta = 0.2, 2.0
    clipped = old_values + np.clip(values - old_values, -eps, eps)  # [0.7, 0.0, 1.2, -0.2]
    unclipped_loss, clipped_loss = _huber(returns - values, delta), _huber(returns - clipped, delta)
    # the cases: the unclipped loss larger (0.5 > 0.245), equal, the clipped larger (0.845 > 0.125), and
    # both in Huber's linear part (error 12 and 9.2 above delta 2)
    np.testing.assert_allclose(unclipped_loss, [0.5, 0.5, 0.125, 22.0], rtol=1e-6)
    np.testing.assert_allclose(clipped_loss, [0.245, 0.5, 0.845, 16.4], rtol=1e-6)
    expected = np.maximum(unclipped_loss, clipped_loss).mean()

    got = critic_loss(_t(values), _t(old_values), _t(returns), clip_range_vf=eps, huber_delta=delta)
    assert got.item() == pytest.approx(expected, rel=1e-6)
    unclipped = critic_loss(_t(values), _t(old_values), _t(returns), clip_range_vf=None, huber_delta=delta)
    assert unclipped.item() == pytest.approx(unclipped_loss.mean(), rel=1e-6)


def test_critic_step_learns_returns_normalized_by_the_updated_statistics():
    """The critic's step: the value statistics take the minibatch's returns first, and Eq. 20 compares the
    critic's normalized values with (R - mean) / std of those statistics."""
    model = _mappo(batch_size=None)
    _collect(model)
    model.policy.set_training_mode(True)
    batch = next(model.rollout_buffer.get_chunks(None, chunked=False))
    with th.no_grad():
        values = model.policy.critic_values_of_input(batch.states, None, None)[0].flatten().numpy()
    returns = batch.returns.flatten().numpy().astype(np.float64)
    norm = model.policy.value_norm
    beta = norm.beta  # ValueNorm's debiased running mean and mean square, from the zero state
    mean = (1 - beta) * returns.mean() / (1 - beta)
    var = max((1 - beta) * (returns**2).mean() / (1 - beta) - mean**2, 1e-2)
    returns_norm = (returns - mean) / np.sqrt(var)
    old = batch.old_values_norm.flatten().numpy()
    clipped = old + np.clip(values - old, -0.2, 0.2)
    expected = np.maximum(_huber(returns_norm - values, 10.0), _huber(returns_norm - clipped, 10.0)).mean()
    assert model._critic_step(batch, 0.2) == pytest.approx(expected, rel=1e-4)


# ---------------------------------------------------------------------------- MAPPO: advantages
def test_advantages_are_normalized_once_over_the_whole_rollout():
    space = spaces.Dict({"obs": spaces.Box(0, 1, (2,), np.float32), "state": spaces.Box(0, 1, (1, 2, 2), np.float32)})
    buffer = ChunkedDictRolloutBuffer(4, space, spaces.Discrete(9), n_envs=2, chunk_length=1)
    raw = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0], [7.0, 18.0]], dtype=np.float32)
    buffer.advantages, buffer.full = raw.copy(), True
    buffer.normalize_advantages()
    expected = (raw - raw.mean()) / (raw.std() + 1e-5)  # mean 5.75, std (ddof 0) 4.9433...
    np.testing.assert_allclose(buffer.advantages, expected, rtol=1e-6)

    # train() serves the rollout-normalized advantages as they are: a minibatch's mean is not 0
    model = _mappo(batch_size=60)  # minibatches of 20 teams of 3 UAVs: 2 per epoch
    _collect(model)
    raw = model.rollout_buffer.advantages.copy()
    expected = (raw - raw.mean()) / (raw.std() + 1e-5)
    served = []
    get_chunks = model.rollout_buffer.get_chunks

    def recording(*args, **kwargs):
        for batch in get_chunks(*args, **kwargs):
            served.append(batch.advantages.flatten().numpy())
            yield batch

    model.rollout_buffer.get_chunks = recording
    model.train()
    assert len(served) == 3 * 2  # n_epochs passes of 2 minibatches
    epoch = np.sort(np.concatenate(served[:2]))
    np.testing.assert_allclose(epoch, np.sort(expected.flatten()), rtol=1e-5, atol=1e-6)
    assert max(abs(batch.mean()) for batch in served) > 1e-3


# ---------------------------------------------------------------------------- MAPPO: target KL
def test_approx_kl_and_the_target_kl_stop():
    log_prob, old_log_prob = np.log([0.5, 0.2, 0.3]), np.log([0.4, 0.4, 0.2])
    log_ratio = log_prob - old_log_prob
    expected = np.mean(np.exp(log_ratio) - 1 - log_ratio)  # E[(r - 1) - log r]
    assert approx_kl(_t(log_prob), _t(old_log_prob)) == pytest.approx(expected, rel=1e-5)
    model = _mappo(target_kl=0.01)
    assert model._kl_stops(0.0151) and not model._kl_stops(0.0149)  # SB3's PPO: above 1.5 target_kl
    assert not _mappo()._kl_stops(1e9)


def test_target_kl_stops_training_at_the_first_minibatch_over_it():
    model = _mappo(target_kl=1e-9)
    _collect(model)
    kls, steps = [], []
    actor_step, optimizer_step = model._actor_step, model._optimizer_step

    def recording_actor_step(batch, clip_range):
        logs = actor_step(batch, clip_range)
        kls.append(logs["approx_kl"])
        return logs

    def recording_optimizer_step(optimizer, loss, parameters):
        steps.append("actor" if optimizer is model.policy.actor_optimizer else "critic")
        optimizer_step(optimizer, loss, parameters)

    model._actor_step, model._optimizer_step = recording_actor_step, recording_optimizer_step
    model.train()
    # the first minibatch meets the rollout's policy (KL 0 up to rounding): both step; the next, after a
    # step, is over the target
    assert kls[0] < 1e-12 and kls[-1] > 1.5e-9 and len(kls) == 2  # (rounding only in the first: below 1e-12)
    assert steps == ["actor", "critic"]
    assert model._n_updates == 1  # the first epoch, not finished


# ---------------------------------------------------------------------------- MAPPO: time limits
def test_team_critic_bootstraps_a_time_limit_end_for_every_uav_of_the_team():
    model = _mappo()
    assert model.critic_group == 3
    norm = model.policy.value_norm
    norm.update(_t([4.0, 8.0, 12.0]))  # statistics away from (0, 1): the denormalization counts
    mean, var = (x.item() for x in norm.mean_var())
    obs = model.env.reset()
    terminal = {"obs": obs["obs"][0], "state": obs["state"][1]}  # UAV 1's agent-specific image of copy 0
    rewards = np.array([1.0, 1.0, 1.0, -2.0, -2.0, -2.0], dtype=np.float32)
    dones = np.ones(6, dtype=bool)
    truncated = {"TimeLimit.truncated": True, "terminal_observation": terminal}
    infos = [truncated, truncated, truncated, *[{"terminal_observation": terminal} for _ in range(3)]]  # copy 1 ends

    model._critic_state = None
    model._bootstrap_time_limits(rewards, dones, infos, model._denormalizer())

    with th.no_grad():  # V of the team state: the "this UAV" and "other UAVs" planes merged
        team = model.policy.critic_input(th.as_tensor(terminal["state"])[None])
        v_norm = model.policy.value_net(model.policy.critic_extractor(team)[0]).item()
    v = v_norm * np.sqrt(var) + mean
    np.testing.assert_allclose(rewards[:3], 1.0 + model.gamma * v, rtol=1e-5)
    np.testing.assert_array_equal(rewards[3:], -2.0)  # a real end: no bootstrap


# ---------------------------------------------------------------------------- IQL and MADDPG
SMALL = dict(buffer_size=400, learning_starts=120, batch_size=32, target_update_interval=5)


def _baseline(algo: str, **kwargs):
    venv = build_vec_env(2, seed=0, max_steps=15, agent_id=True, **ALGO_ENV_KWARGS[algo])
    model = BASELINES[algo](env=venv, seed=0, **{**SMALL, **kwargs})
    model.learn(200)
    return model


def _losses_of_one_step(model, samples) -> list[float]:
    """The losses ``_train_step`` hands to its optimizers, in order, without any step taken."""
    losses = []
    model._clip_and_step = lambda optimizer, loss, params: losses.append(loss.item())
    model._train_step(samples)
    return losses


@pytest.mark.parametrize("double_q", [False, True])
def test_iql_td_target(double_q):
    model = _baseline("iql", double_q=double_q)
    samples = model.replay_buffer.sample(32)
    samples = samples._replace(dones=(th.arange(32) % 3 == 0).float())  # some real ends (the replay has time limits)
    policy = model.policy
    with th.no_grad():
        next_online = policy.q_values(samples.next_observations).numpy()
        next_target = policy.q_values(samples.next_observations, target=True).numpy()
        q = policy.q_values(samples.observations).numpy()
    rewards, dones = samples.rewards.numpy()[:, None], samples.dones.numpy()[:, None]
    if double_q:  # the online network picks the next move, the target network values it
        next_q = np.take_along_axis(next_target, next_online.argmax(-1)[..., None], -1)[..., 0]
    else:
        next_q = next_target.max(-1)
    targets = rewards + model.gamma * (1 - dones) * next_q  # r + γ (1 - done) max_a' Q'(o', a'), per UAV
    chosen = np.take_along_axis(q, samples.actions.numpy()[..., None], -1)[..., 0]
    expected = _huber(chosen - targets, 1.0).mean()  # smooth L1
    assert _losses_of_one_step(model, samples) == pytest.approx([expected], rel=1e-5)


def test_maddpg_actor_loss(monkeypatch):
    import sb3_mets.maddpg.maddpg as maddpg_module

    n_actions = 9
    # the actors' actions without Gumbel noise (their greedy one-hot), so that the test can repeat them
    monkeypatch.setattr(
        maddpg_module,
        "gumbel_softmax_actions",
        lambda logits, temperature: th.nn.functional.one_hot(logits.argmax(-1), n_actions).float(),
    )
    model = _baseline("maddpg", logit_reg=0.05)
    samples = model.replay_buffer.sample(16)
    policy = model.policy
    critic = policy.critics[0]
    with th.no_grad():
        logits = policy.logits(samples.observations)  # (N, U, A)
        own = th.nn.functional.one_hot(logits.argmax(-1), n_actions).float()
        taken = th.nn.functional.one_hot(samples.actions, n_actions).float()
        features = critic.encoder(team_state(samples.states))
    n, u = samples.actions.shape
    q_sum = 0.0
    for i in range(u):  # Q(s, a_1..a_U) with UAV i's action from its actor, the others' from the replay
        joint = taken.clone()
        joint[:, i] = own[:, i]
        with th.no_grad():
            q_sum += critic(features, joint).sum().item()
    expected = -q_sum / (n * u) + 0.05 * float((logits.numpy() ** 2).mean())
    critic_loss_value, actor_loss_value = _losses_of_one_step(model, samples)
    assert actor_loss_value == pytest.approx(expected, rel=1e-5)
