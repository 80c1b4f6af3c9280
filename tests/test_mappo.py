"""MAPPO and its variants: networks, recurrent critic state, value normalization, learning, save/load."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import torch as th
from gymnasium import spaces

from sb3_mets.common.conv_lstm import ConvLSTM
from sb3_mets.common.extractors import StateMLPExtractor, STEEExtractor
from sb3_mets.common.noisy import NoisyLinear
from sb3_mets.common.value_norm import ValueNorm
from sb3_mets.envs import make_vec_env
from sb3_mets.mappo import ETSMAPPO, GCLAMAPPO, MAPPO, MAPPO_VARIANTS, STEEMAPPO

SMALL = dict(n_steps=20, batch_size=120, n_epochs=2)


def _venv(gcla=False, copies=2, seed=0, **kw):
    return make_vec_env(copies, seed=seed, obs_type="dict", gcla=gcla, max_steps=15, **kw)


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


def test_sample_categorical_is_torch_multinomial():
    """The written-out draw gives torch.multinomial's samples from the same generator state, and leaves the
    generator where multinomial does (so seeded runs are unchanged by it)."""
    from sb3_mets.mappo.policies import sample_categorical

    probs = th.softmax(th.randn(24, 9, generator=th.Generator().manual_seed(1)) * 3, dim=-1)
    probs[0] = th.tensor([0.0, 0.0, 1.0, 0, 0, 0, 0, 0, 0])  # a certain move
    for seed in range(300):
        th.manual_seed(seed)
        expected, after = th.multinomial(probs, 1).squeeze(-1), th.rand(3)
        th.manual_seed(seed)
        got, got_after = sample_categorical(probs), th.rand(3)
        assert th.equal(got, expected) and th.equal(got_after, after)
    assert got[0] == 2


def test_run_layers_matches_the_modules_in_inference_and_calls_them_in_training():
    from sb3_mets.common.mlp import run_layers

    th.manual_seed(0)
    net = th.nn.Sequential(
        th.nn.Flatten(), th.nn.LayerNorm(12), th.nn.Sequential(th.nn.Linear(12, 8), th.nn.ReLU()), th.nn.Tanh()
    )
    head = th.nn.Linear(8, 3)
    x = th.randn(5, 3, 4)
    with th.no_grad():
        expected = head(net(x))
    with th.inference_mode():
        assert th.equal(run_layers((net, head), x), expected)  # functional path, the same bits
    calls = []
    head.register_forward_hook(lambda *args: calls.append(1))
    out = run_layers((net, head), x)  # with autograd: the modules themselves (hooks run)
    assert calls and out.requires_grad and th.equal(out.detach(), expected)


def test_parallel_updates_reproducible_and_close_to_sequential():
    """The critic's update in a second thread: the same seed gives the same parameters, and the updates are
    those of the sequential loop up to float rounding (one torch thread against two)."""
    if th.get_num_threads() < 2:
        pytest.skip("needs 2 torch threads")

    def run(parallel):
        model = MAPPO("MAPPOPolicy", _venv(seed=5), seed=5, parallel_updates=parallel, **SMALL)
        model.learn(240)
        assert (model._update_pool() is not None) == parallel
        return th.cat([p.detach().flatten() for p in model.policy.parameters()])

    threads = th.get_num_threads()
    first = run(True)
    assert th.get_num_threads() == threads  # restored after each update phase
    assert th.equal(first, run(True))
    assert th.allclose(first, run(False), atol=1e-4)
    assert MAPPO("MAPPOPolicy", _venv(), **SMALL)._update_pool() is not None  # default: on for an MLP critic
    assert ETSMAPPO("MAPPOPolicy", _venv(gcla=True), **SMALL)._update_pool() is None  # and off for STEE
    assert MAPPO("MAPPOPolicy", _venv(), target_kl=0.01, **SMALL)._update_pool() is None
    with pytest.raises(ValueError, match="parallel_updates='yes' must be True, False or None"):
        MAPPO("MAPPOPolicy", _venv(), parallel_updates="yes", **SMALL)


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
        MAPPO("MAPPOPolicy", make_vec_env(1))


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
            v, _ = model.policy.critic_values_of_input(  # the buffer keeps the critic's input
                batch.observations["state"][:, :, 0], batch.critic_states, batch.episode_starts[:, :, 0]
            )
        assert th.allclose(v, batch.old_values_norm[:, :, 0], atol=1e-5)
        assert batch.observations["obs"].shape[:3] == (10, 6, 3)  # T, chunks of all copies, UAVs


@pytest.mark.parametrize("name", sorted(MAPPO_VARIANTS))
def test_short_learn_each_variant(name, tmp_path):
    cls = MAPPO_VARIANTS[name]
    model = cls("MAPPOPolicy", _venv(gcla=cls.gcla), seed=0, **SMALL)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(240)
    assert model.num_timesteps >= 240
    after = list(model.policy.parameters())
    assert any(not th.equal(a, b) for a, b in zip(before, after))  # both networks moved
    assert model.policy.value_norm.debiasing_term.item() > 0
    model.save(tmp_path / "m.zip")
    loaded = cls.load(tmp_path / "m.zip")
    assert type(loaded) is cls and type(loaded.policy.critic_extractor) is type(model.policy.critic_extractor)


def test_same_seed_same_training():
    def run():
        model = ETSMAPPO("MAPPOPolicy", _venv(gcla=True, seed=4), seed=4, **SMALL)
        model.learn(240)
        return th.cat([p.detach().flatten() for p in model.policy.parameters()])

    assert th.equal(run(), run())


_LOAD_AND_ACT = """
import sys, numpy as np
from sb3_mets.mappo import ETSMAPPO
from sb3_mets.envs import make_vec_env
model = ETSMAPPO.load(sys.argv[1])
obs = make_vec_env(2, seed=9, obs_type="dict", gcla=True, max_steps=15).reset()
np.save(sys.argv[2], model.predict(obs, deterministic=True)[0])
"""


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
