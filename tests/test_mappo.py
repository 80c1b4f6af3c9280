"""MAPPO and its variants: networks, recurrent critic state, value normalization, learning, save/load."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import torch as th
from gymnasium import spaces

from sb3_mets.common.nets.conv_lstm import ConvLSTM
from sb3_mets.common.nets.extractors import StateMLPExtractor, STEEExtractor
from sb3_mets.common.nets.noisy import NoisyLinear
from sb3_mets.common.nets.value_norm import ValueNorm
from sb3_mets.envs import build_vec_env
from sb3_mets.mappo import ETSMAPPO, GCLAMAPPO, MAPPO, MAPPO_VARIANTS, STEEMAPPO

SMALL = dict(n_steps=20, batch_size=120, n_epochs=2)


def _venv(gcla=False, copies=2, seed=0, **kw):
    return build_vec_env(copies, seed=seed, obs_type="dict", gcla=gcla, max_steps=15, **kw)


# ---------------------------------------------------------------------------- building blocks
def test_noisy_linear_resamples_in_training_and_is_deterministic_in_eval():
    th.manual_seed(0)
    layer = NoisyLinear(5, 3, sigma0=0.5)
    assert th.allclose(layer.weight_sigma, th.full((3, 5), 0.5 / np.sqrt(5)))
    x = th.randn(4, 5)
    layer.train()
    a = layer(x)
    assert th.equal(a, layer(x))  # same noise until resampled
    layer.reset_noise()
    b = layer(x)
    assert not th.allclose(a, b)
    layer.eval()
    mean = th.nn.functional.linear(x, layer.weight_mu, layer.bias_mu)
    assert th.equal(layer(x), mean)
    layer.reset_noise()
    assert th.equal(layer(x), mean)
    # the noise has learnable scale: sigma gets gradients in training
    layer.train()
    layer(x).sum().backward()
    assert layer.weight_sigma.grad is not None and layer.weight_sigma.grad.abs().sum() > 0


def test_value_norm_tracks_statistics():
    norm = ValueNorm(beta=0.9)
    rng = np.random.default_rng(0)
    for _ in range(200):
        norm.update(th.as_tensor(rng.normal(5.0, 2.0, 512), dtype=th.float32))
    mean, var = norm.mean_var()
    assert mean.item() == pytest.approx(5.0, abs=0.2)
    assert var.sqrt().item() == pytest.approx(2.0, abs=0.2)
    x = th.tensor([1.0, 5.0, 9.0])
    assert th.allclose(norm.denormalize(norm.normalize(x)), x, atol=1e-5)
    assert norm.normalize(th.tensor(5.0)).abs().item() < 0.15


def test_conv_lstm_resets_at_episode_start():
    th.manual_seed(0)
    net = ConvLSTM(2, (4, 4))
    x = th.randn(3, 1, 2, 5, 5)
    state = net.initial_state(1, 5, 5)
    out, _ = net(x, state, th.zeros(3, 1))
    x2 = x.clone()
    x2[0] += 1.0  # change the first step
    out2, _ = net(x2, state, th.zeros(3, 1))
    assert not th.allclose(out[2], out2[2])  # memory: step 2 depends on step 0
    starts = th.tensor([[0.0], [1.0], [0.0]])  # a new episode at step 1
    out3, _ = net(x, state, starts)
    out4, _ = net(x2, state, starts)
    assert th.allclose(out3[1:], out4[1:])  # nothing crosses the episode start


def test_stee_value_depends_on_earlier_steps_of_the_episode_only():
    th.manual_seed(1)
    space = spaces.Box(0.0, 1.0, (6, 8, 8), dtype=np.float32)
    stee = STEEExtractor(space, noisy_channels=4, hidden_channels=(4, 4), pool=2, features_dim=16).eval()
    x = th.rand(6, 2, 6, 8, 8)
    x2 = x.clone()
    x2[1] = th.rand(2, 6, 8, 8)  # another input at step 1
    state = stee.initial_state(2)
    zeros = th.zeros(6, 2)
    f1, _ = stee(x, state, zeros)
    f2, _ = stee(x2, state, zeros)
    assert th.allclose(f1[0], f2[0]) and not th.allclose(f1[4], f2[4])
    starts = zeros.clone()
    starts[3] = 1.0  # new episodes at step 3
    g1, _ = stee(x, state, starts)
    g2, _ = stee(x2, state, starts)
    assert not th.allclose(g1[2], g2[2]) and th.allclose(g1[3:], g2[3:])
    # one step at a time, carrying the state, gives the same as the unrolled sequence
    s, steps = state, []
    for t in range(6):
        f, s = stee(x[t], s, starts[t])
        steps.append(f)
    assert th.allclose(th.stack(steps), g1, atol=1e-6)
    with pytest.raises(ValueError, match="two or more"):
        STEEExtractor(space, hidden_channels=(4,))


def test_sample_categorical_is_the_action_distributions_draw():
    """Acting's written-out draw gives SB3's CategoricalDistribution's samples (torch.multinomial's) from the same
    generator state, leaves the generator where it does (so seeded runs are those of the distribution), and
    the log-probabilities of the distribution."""
    from stable_baselines3.common.distributions import CategoricalDistribution

    from sb3_mets.mappo.policies import sample_categorical

    logits = th.randn(24, 9, generator=th.Generator().manual_seed(1)) * 3
    logits[0] = th.tensor([-1e9, -1e9, 0.0, -1e9, -1e9, -1e9, -1e9, -1e9, -1e9])  # a certain move
    distribution = CategoricalDistribution(9)
    for seed in range(300):
        th.manual_seed(seed)
        expected = distribution.proba_distribution(logits).get_actions()
        after = th.rand(3)
        th.manual_seed(seed)
        got, log_prob = sample_categorical(logits)
        assert th.equal(got, expected) and th.equal(th.rand(3), after)
        assert th.allclose(log_prob, distribution.log_prob(got), atol=1e-6)
    assert got[0] == 2


def test_acting_calls_the_modules_so_forward_hooks_run():
    model = MAPPO("MAPPOPolicy", _venv(), seed=0, **SMALL)
    calls = []
    for name in ("actor_net", "critic_extractor", "value_net"):
        getattr(model.policy, name).register_forward_hook(lambda *args, name=name: calls.append(name))
    model.learn(120)  # one rollout: the actor and the critic at every step, in inference mode
    assert all(calls.count(name) >= 20 for name in ("actor_net", "critic_extractor", "value_net"))


def test_policy_networks_shapes_and_critics():
    venv = _venv()
    model = MAPPO("MAPPOPolicy", venv, **SMALL)
    assert isinstance(model.policy.critic_extractor, StateMLPExtractor) and model.policy.critic_state_shape is None
    assert model.policy.net_arch == [64, 64]
    ets = ETSMAPPO("MAPPOPolicy", _venv(gcla=True), **SMALL)
    assert isinstance(ets.policy.critic_extractor, STEEExtractor)
    assert ets._critic_state.shape[0] == 2  # team critic: one state per env copy
    per_uav = STEEMAPPO("MAPPOPolicy", _venv(), policy_kwargs={"team_critic": False}, **SMALL)
    assert per_uav._critic_state.shape[0] == 6
    with pytest.raises(ValueError, match="obs_type='dict'"):
        MAPPO("MAPPOPolicy", build_vec_env(1))


@pytest.mark.parametrize("cls, gcla", [(ETSMAPPO, False), (GCLAMAPPO, False), (MAPPO, True), (STEEMAPPO, True)])
def test_variant_refuses_env_with_other_gcla(cls, gcla):
    with pytest.raises(ValueError, match="gcla"):
        cls("MAPPOPolicy", _venv(gcla=gcla), **SMALL)


def test_training_unroll_from_stored_states_reproduces_rollout_values():
    """BPTT from the chunk-start states stored in the buffer gives exactly the rollout's values."""
    model = STEEMAPPO("MAPPOPolicy", _venv(copies=2), n_steps=30, chunk_length=10, noisy_rollouts=False, seed=3)
    model._setup_learn(90, callback=None)
    from stable_baselines3.common.callbacks import CallbackList

    callback = CallbackList([])
    callback.init_callback(model)
    for _ in range(2):  # the second rollout starts from a carried, non-zero state
        model.collect_rollouts(model.env, callback, model.rollout_buffer, 30)
    buffer = model.rollout_buffer
    assert np.abs(buffer.critic_states).sum() > 0
    model.policy.set_training_mode(False)
    for batch in buffer.get_chunks(None, chunked=True):
        with th.no_grad():
            # the buffer keeps the critic's input: the team state, one per copy
            v, _ = model.policy.critic_values_of_input(batch.states, batch.critic_states, batch.episode_starts)
        assert th.allclose(v, batch.old_values_norm, atol=1e-5)
        assert batch.obs.shape[:3] == (10, 6, 3)  # T, chunks of all copies, UAVs
        assert batch.states.shape[:2] == batch.returns.shape == (10, 6)  # one per chunk of a copy's team


@pytest.mark.parametrize("name", sorted(MAPPO_VARIANTS))
def test_short_learn_each_variant(name, tmp_path):
    cls = MAPPO_VARIANTS[name]
    model = cls("MAPPOPolicy", _venv(gcla=cls.env_reads["gcla"]), seed=0, **SMALL)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(240)
    assert model.num_timesteps >= 240
    after = list(model.policy.parameters())
    assert any(not th.equal(a, b) for a, b in zip(before, after))  # both networks moved
    assert model.policy.value_norm.debiasing_term.item() > 0
    model.save(tmp_path / "m.zip")
    loaded = cls.load(tmp_path / "m.zip")
    assert type(loaded) is cls and type(loaded.policy.critic_extractor) is type(model.policy.critic_extractor)


def test_critic_epochs_limit_the_critic_steps_and_leave_the_actor_alone(monkeypatch):
    """critic_epochs 1 of 3: a critic step per minibatch in the first pass only; the actor's updates (on the
    rollout's advantages) are those of the run with a critic step in every pass, to the bit. 7 of 3: every pass."""
    steps = []
    critic_step = ETSMAPPO._critic_step
    monkeypatch.setattr(ETSMAPPO, "_critic_step", lambda self, *a: steps.append(self.critic_epochs) or critic_step(self, *a))

    def one_rollout(critic_epochs):
        model = ETSMAPPO(
            "MAPPOPolicy", _venv(gcla=True, seed=3), seed=3, n_steps=20, batch_size=60, n_epochs=3, critic_epochs=critic_epochs
        )
        model.learn(120)  # one rollout (20 steps x 6 slots), one train()
        return model

    full, one, more = one_rollout(None), one_rollout(1), one_rollout(7)
    assert full.critic_epochs == 3 and steps.count(3) == 3 * 2 and steps.count(1) == 2  # 2 minibatches per pass
    assert steps.count(7) == 3 * 2  # more than n_epochs: every pass, the same training as None
    assert all(th.equal(a, b) for a, b in zip(full.policy.parameters(), more.policy.parameters()))
    for a, b in zip(full.policy.actor_parameters, one.policy.actor_parameters):
        assert th.equal(a, b)
    assert any(not th.equal(a, b) for a, b in zip(full.policy.critic_parameters, one.policy.critic_parameters))
    with pytest.raises(ValueError, match=r"critic_epochs=0 must be >= 1 or None"):
        ETSMAPPO("MAPPOPolicy", _venv(gcla=True), n_steps=20, n_epochs=3, critic_epochs=0)


def test_same_seed_same_training():
    def run():
        model = ETSMAPPO("MAPPOPolicy", _venv(gcla=True, seed=4), seed=4, **SMALL)
        model.learn(240)
        return th.cat([p.detach().flatten() for p in model.policy.parameters()])

    assert th.equal(run(), run())


_LOAD_AND_ACT = """
import sys, numpy as np
from sb3_mets.mappo import ETSMAPPO
from sb3_mets.envs import build_vec_env
model = ETSMAPPO.load(sys.argv[1])
obs = build_vec_env(2, seed=9, obs_type="dict", gcla=True, max_steps=15).reset()
np.save(sys.argv[2], model.predict(obs, deterministic=True)[0])
"""


@pytest.mark.slow
def test_save_load_in_fresh_process_gives_same_actions(tmp_path):
    model = ETSMAPPO("MAPPOPolicy", _venv(gcla=True), seed=0, **SMALL)
    model.learn(120)
    model.save(tmp_path / "ets.zip")
    obs = _venv(gcla=True, seed=9).reset()
    expected, _ = model.predict(obs, deterministic=True)
    subprocess.run([sys.executable, "-c", _LOAD_AND_ACT, str(tmp_path / "ets.zip"), str(tmp_path / "a.npy")], check=True)
    assert np.array_equal(np.load(tmp_path / "a.npy"), expected)
    # deterministic prediction ignores the critic's noise
    assert np.array_equal(model.predict(obs, deterministic=True)[0], expected)
