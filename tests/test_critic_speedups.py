"""The STEE critic's speed tricks (the STEE extractor's helpers and ConvLSTM.forward, each beside what it speeds
up) against the straightforward forms they replace: the same values and gradients on random inputs with the
same weights, and saved models' parameters unchanged."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from torch import nn

from sb3_mets.common.nets.conv_lstm import ConvLSTM
from sb3_mets.common.nets.extractors import STEEExtractor, avg_pool_by_matmul, avg_pool_matrix, per_cell_linear
from sb3_mets.common.nets.noisy import NoisyLinear
from sb3_mets.envs import build_vec_env
from sb3_mets.mappo import ETSMAPPO

TOL = 1e-5


def _cell_step(cell, x, h, c):
    """One ConvLSTM cell's step as Shi et al. write it: the four gates from the chunks of its convolution."""
    i, f, o, g = cell.gates(th.cat([x, h], dim=1)).chunk(4, dim=1)
    c = th.sigmoid(f) * c + th.sigmoid(i) * th.tanh(g)
    return th.sigmoid(o) * th.tanh(c), c


def _plain_unroll(conv_lstm: ConvLSTM, x, state, episode_starts):
    """The ConvLSTM unrolled the plain way: every step, every layer, each cell's step (:func:`_cell_step`), the
    state multiplied by the keep mask at every step."""
    hs = [state[:, k, 0] for k in range(conv_lstm.n_layers)]
    cs = [state[:, k, 1] for k in range(conv_lstm.n_layers)]
    outputs = []
    for t in range(x.shape[0]):
        keep = (1.0 - episode_starts[t].float()).view(-1, 1, 1, 1)
        inp = x[t]
        for k, cell in enumerate(conv_lstm.cells):
            hs[k], cs[k] = _cell_step(cell, inp, hs[k] * keep, cs[k] * keep)
            inp = hs[k]
        outputs.append(inp)
    final = th.stack([th.stack([h, c], dim=1) for h, c in zip(hs, cs)], dim=1)
    return th.stack(outputs), final


def _plain_stee(ex: STEEExtractor, pool: int, observations, state, episode_starts):
    """STEE's forward the plain way: NoisyLinear on the channels-last image, nn.AvgPool2d, the plain unroll."""
    T, N = observations.shape[:2]
    x = ex.norm(observations.flatten(0, 1))
    x = ex.noisy(x.permute(0, 2, 3, 1)).permute(0, 3, 1, 2)
    x = nn.AvgPool2d(pool, ceil_mode=True)(th.relu(x)) if pool > 1 else th.relu(x)
    out, state = _plain_unroll(ex.conv_lstm, x.reshape(T, N, -1, ex.height, ex.width), state, episode_starts)
    return ex.head(out.flatten(0, 1)).reshape(T, N, -1), state


def _grads(module: nn.Module, loss: th.Tensor) -> dict[str, th.Tensor]:
    module.zero_grad()
    loss.backward()
    return {name: None if p.grad is None else p.grad.clone() for name, p in module.named_parameters()}


def _assert_close_grads(got: dict, expected: dict) -> None:
    assert got.keys() == expected.keys()
    assert any(g is not None for g in expected.values())
    for name in expected:
        if expected[name] is None:  # in eval mode NoisyNet's σ takes no part
            assert got[name] is None, name
            continue
        scale = max(1.0, expected[name].abs().max().item())
        assert th.allclose(got[name], expected[name], atol=TOL * scale, rtol=TOL), name


@pytest.mark.parametrize("channels", [(4, 4), (3, 3, 3)])
def test_the_conv_lstm_unroll_is_the_plain_step_by_step_one(channels):
    th.manual_seed(0)
    conv_lstm = ConvLSTM(5, channels)
    T, N, H, W = 6, 4, 5, 7
    x = th.randn(T, N, 5, H, W, requires_grad=True)
    state = th.randn(N, *conv_lstm.state_shape(H, W))
    starts = th.zeros(T, N)
    starts[0, 1] = starts[3, 0] = starts[3, 2] = 1.0  # resets at some steps only, for some samples
    out, final = conv_lstm(x, state, starts)
    ref_out, ref_final = _plain_unroll(conv_lstm, x, state, starts)
    assert out.shape == ref_out.shape and final.shape == ref_final.shape
    assert th.allclose(out, ref_out, atol=TOL) and th.allclose(final, ref_final, atol=TOL)
    weights = th.randn_like(out)
    got = _grads(conv_lstm, (out * weights).sum() + final.square().sum())
    x_grad = x.grad.clone()
    x.grad = None
    expected = _grads(conv_lstm, (ref_out * weights).sum() + ref_final.square().sum())
    _assert_close_grads(got, expected)
    assert th.allclose(x_grad, x.grad, atol=TOL)
    # a reset zeroes the state: the sample that restarts at step 3 forgets where it came from
    other = state.clone()
    other[0] += 1.0
    out_other, _ = conv_lstm(x, other, starts)
    assert not th.allclose(out_other[:3, 0], out[:3, 0]) and th.allclose(out_other[3:, 0], out[3:, 0])


def test_per_cell_linear_is_the_linear_over_each_cells_channels():
    th.manual_seed(2)
    images = th.randn(3, 5, 4, 6, requires_grad=True)
    weight, bias = th.randn(7, 5, requires_grad=True), th.randn(7, requires_grad=True)
    out = per_cell_linear(images, weight, bias)
    ref = nn.functional.linear(images.permute(0, 2, 3, 1), weight, bias).permute(0, 3, 1, 2)
    assert out.shape == (3, 7, 4, 6) and out.is_contiguous()
    assert th.allclose(out, ref, atol=TOL)
    g = th.randn_like(out)
    got = th.autograd.grad((out * g).sum(), (images, weight, bias))
    expected = th.autograd.grad((ref * g).sum(), (images, weight, bias))
    for a, b in zip(got, expected):
        assert th.allclose(a, b, atol=TOL)


@pytest.mark.parametrize(("height", "width", "pool"), [(20, 20, 2), (7, 9, 2), (7, 9, 3), (5, 6, 4)])
def test_avg_pool_by_matmul_is_avg_pool2d_with_ceil_mode(height, width, pool):
    th.manual_seed(3)
    images = th.randn(2, 3, height, width, requires_grad=True)
    out = avg_pool_by_matmul(images, avg_pool_matrix(height, pool), avg_pool_matrix(width, pool))
    ref = nn.AvgPool2d(pool, ceil_mode=True)(images)  # cut windows at the border: their own divisors
    assert out.shape == ref.shape
    assert th.allclose(out, ref, atol=TOL)
    g = th.randn_like(out)
    (got,) = th.autograd.grad((out * g).sum(), images)
    (expected,) = th.autograd.grad((ref * g).sum(), images)
    assert th.allclose(got, expected, atol=TOL)


def test_noisy_linear_weight_bias_is_what_forward_applies():
    th.manual_seed(4)
    layer = NoisyLinear(4, 3)
    x = th.randn(5, 4)
    weight, bias = layer.weight_bias()
    assert not th.equal(weight, layer.weight_mu)  # training mode: μ + σ ε
    assert th.allclose(layer(x), x @ weight.T + bias)
    layer.eval()
    weight, bias = layer.weight_bias()
    assert weight is layer.weight_mu and bias is layer.bias_mu


@pytest.mark.parametrize("pool", [1, 2, 3])
@pytest.mark.parametrize("training", [True, False])
def test_stee_values_and_gradients_on_a_fixed_batch_are_the_plain_forms(pool, training):
    th.manual_seed(5)
    space = spaces.Box(0.0, 1.0, (7, 10, 10), dtype=np.float32)
    ex = STEEExtractor(space, pool=pool, features_dim=16).train(training)
    head = nn.Linear(16, 1)
    T, N = 5, 3
    obs = th.rand(T, N, 7, 10, 10)
    state = 0.1 * th.randn(N, *ex.state_shape)
    starts = th.zeros(T, N)
    starts[2, 1] = 1.0
    features, final = ex(obs, state, starts)
    ref_features, ref_final = _plain_stee(ex, pool, obs, state, starts)
    assert th.allclose(features, ref_features, atol=TOL) and th.allclose(final, ref_final, atol=TOL)
    got = _grads(ex, head(features).square().mean())
    expected = _grads(ex, head(ref_features).square().mean())
    _assert_close_grads(got, expected)
    # one step (rollout): the same as the first step of the sequence
    step, _ = ex(obs[0], state, starts[0])
    assert th.allclose(step, features[0], atol=TOL)


def test_stee_parameters_and_saved_state_keep_their_names():
    """A saved ets_mappo model's critic keeps loading: the pooling matrices are made from the sizes, not saved,
    so the state dict holds the same entries as a model saved with the plain forms (nn.AvgPool2d, no buffer)."""
    ex = STEEExtractor(spaces.Box(0.0, 1.0, (7, 20, 20), dtype=np.float32))
    assert set(ex.state_dict()) == {
        "norm.weight",
        "norm.bias",
        "noisy.weight_mu",
        "noisy.weight_sigma",
        "noisy.bias_mu",
        "noisy.bias_sigma",
        "noisy.eps_in",
        "noisy.eps_out",
        "conv_lstm.cells.0.gates.weight",
        "conv_lstm.cells.0.gates.bias",
        "conv_lstm.cells.1.gates.weight",
        "conv_lstm.cells.1.gates.bias",
        "head.1.weight",
        "head.1.bias",
    }
    plain = {k: v for k, v in ex.state_dict().items()}  # what a model without the pooling buffers saved
    other = STEEExtractor(spaces.Box(0.0, 1.0, (7, 20, 20), dtype=np.float32))
    other.load_state_dict(plain, strict=True)
    assert th.equal(other.pool_rows, ex.pool_rows)


def test_saved_ets_mappo_model_loads_with_the_same_critic_values(tmp_path):
    venv = build_vec_env(2, seed=0, obs_type="dict", gcla=True)
    model = ETSMAPPO("MAPPOPolicy", venv, n_steps=10, batch_size=30, n_epochs=1, seed=0)
    model.learn(60)
    model.save(tmp_path / "ets.zip")
    loaded = ETSMAPPO.load(tmp_path / "ets.zip")
    obs = venv.reset()
    state_obs = th.as_tensor(obs["state"][::3])
    for policy in (model.policy, loaded.policy):
        policy.critic_extractor.eval()
    with th.no_grad():
        values, _ = model.policy.critic_values(state_obs, model.policy.initial_critic_state(2), th.ones(2))
        loaded_values, _ = loaded.policy.critic_values(state_obs, loaded.policy.initial_critic_state(2), th.ones(2))
    assert th.equal(values, loaded_values)
