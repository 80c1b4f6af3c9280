"""The learners' speed tricks, one helper each, with its reason; docs/PERFORMANCE.md ("Training throughput")
gives what each saves in the training benchmark. Each computes what the plain code does (the same draws,
the same values up to rounding) and differs from it in cost only.

- :func:`sample_categorical`: acting draws from the actor's logits without a ``torch.distributions`` object;
- :func:`per_cell_linear`, :func:`avg_pool_by_matmul` (with :func:`avg_pool_matrix`): the STEE critic's
  full-resolution stage (NoisyNet over each cell, ReLU, pooling) on contiguous images, the pooling a product;
- :func:`unroll_conv_lstm`: the ConvLSTM's unroll with fewer operations per step;
- :func:`lstm_over_sequences`: sb3-contrib's recurrent policies' LSTM pass over a minibatch of sequences in
  one call instead of one call per step.
"""

from __future__ import annotations

import torch as th

__all__ = [
    "sample_categorical",
    "per_cell_linear",
    "avg_pool_matrix",
    "avg_pool_by_matmul",
    "unroll_conv_lstm",
    "lstm_over_sequences",
]


def sample_categorical(logits: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """One draw per row of the logits (N, K), and its log-probability: the draw of SB3's
    ``CategoricalDistribution`` (``proba_distribution(logits).get_actions()``) from the same random numbers,
    leaving the generator in the same state, and its ``log_prob`` up to rounding.

    Why: at rollout batch sizes (24 observations per VecEnv step) building and validating the
    ``torch.distributions.Categorical`` object costs more than the 64-64 actor itself. The draw is what
    ``torch.multinomial(probs, 1)`` computes on the CPU for one sample (the probabilities divided by
    exponential draws, then the argmax; ``tests/test_mappo.py`` checks the equality).
    """
    log_probs = th.log_softmax(logits, dim=-1)
    probs = log_probs.exp()
    actions = (probs / th.empty_like(probs).exponential_()).argmax(dim=-1)
    return actions, log_probs.gather(-1, actions.unsqueeze(-1)).squeeze(-1)


def per_cell_linear(images: th.Tensor, weight: th.Tensor, bias: th.Tensor) -> th.Tensor:
    """``F.linear`` over every cell's channel vector of images (B, C, H, W): (B, C_out, H, W), the values of
    ``F.linear(images.permute(0, 2, 3, 1), weight, bias).permute(0, 3, 1, 2)``.

    Why: the permuted form leaves a channels-last result (and a channels-last gradient), which the STEE
    critic's ReLU, pooling and their backward passes (on full-resolution images, the critic's largest
    tensors) read through strides; one ``baddbmm`` over the flattened cells gives a contiguous image.
    """
    b, c, h, w = images.shape
    out = th.baddbmm(bias[:, None].expand(b, -1, h * w), weight.expand(b, -1, -1), images.reshape(b, c, h * w))
    return out.view(b, -1, h, w)


def avg_pool_matrix(size: int, pool: int) -> th.Tensor:
    """The matrix (size, ceil(size / pool)) of ``avg_pool1d(pool, ceil_mode=True)`` along one axis: column j holds
    the weights of window j, with the pooling's own divisor for a window cut by the border. Built by pooling
    the unit vectors, so it is that pooling's linear map."""
    return th.nn.functional.avg_pool1d(th.eye(size).unsqueeze(1), pool, ceil_mode=True).squeeze(1)


def avg_pool_by_matmul(images: th.Tensor, rows: th.Tensor, cols: th.Tensor) -> th.Tensor:
    """``nn.AvgPool2d(pool, ceil_mode=True)`` of images (B, C, H, W) as two matrix products, rowsᵀ · image · cols,
    with ``rows = avg_pool_matrix(H, pool)`` and ``cols = avg_pool_matrix(W, pool)``: the window mean is the
    mean over its rows of the mean over its columns (the divisor of a cut window, its cells inside, is the
    product of the two axes' counts); the pooling's values up to the order of the sums.

    Why: at the STEE critic's sizes (400 images of 8 × 20 × 20 per minibatch) the CPU pooling kernel's backward
    pass is among the critic's costliest operations; matrix products and their transposes cost a fraction.
    """
    return th.matmul(rows.t(), images @ cols)


def unroll_conv_lstm(cells, x: th.Tensor, state: th.Tensor, episode_starts: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """:class:`~sb3_mets.common.conv_lstm.ConvLSTM`'s unroll: the cells ``cells`` stacked, over ``x`` (T, N, C, H, W)
    from ``state`` (N, layers, 2, hidden, H, W), the state zeroed before a step where ``episode_starts`` (T, N) is
    1. Returns the top layer's h at every step (T, N, hidden, H, W) and the final state; the values of calling
    each cell (``ConvLSTMCell.forward``) step by step, layer by layer.

    Why, three savings of the plain loop's per-operation cost, which dominates at these small images:

    - the steps of ``x`` taken with one ``unbind`` (indexing ``x[t]`` makes autograd write each step's gradient
      into a zero-filled copy of the whole sequence: T such copies per backward pass);
    - the gates i, f, o through one sigmoid (they are consecutive channels of the cell's one gate convolution);
    - the state multiplied by the keep mask only at steps where an episode starts (elsewhere the mask is 1).
    """
    n_layers = len(cells)
    hs = [state[:, k, 0] for k in range(n_layers)]
    cs = [state[:, k, 1] for k in range(n_layers)]
    starts = episode_starts.float()
    outputs = []
    for t, inp in enumerate(x.unbind(0)):
        reset = bool(starts[t].any())
        keep = (1.0 - starts[t]).view(-1, 1, 1, 1)
        for k, cell in enumerate(cells):
            n = cell.hidden_channels
            h, c = (hs[k] * keep, cs[k] * keep) if reset else (hs[k], cs[k])
            gates = cell.gates(th.cat([inp, h], dim=1))
            ifo = th.sigmoid(gates[:, : 3 * n])  # i, f, o (ConvLSTMCell's order), then the candidate g
            c = ifo[:, n : 2 * n] * c + ifo[:, :n] * th.tanh(gates[:, 3 * n :])
            h = ifo[:, 2 * n :] * th.tanh(c)
            hs[k], cs[k] = h, c
            inp = h
        outputs.append(inp)
    final = th.stack([th.stack([h, c], dim=1) for h, c in zip(hs, cs)], dim=1)
    return th.stack(outputs), final


def lstm_over_sequences(
    features: th.Tensor, lstm_states: tuple[th.Tensor, th.Tensor], episode_starts: th.Tensor, lstm: th.nn.LSTM
) -> tuple[th.Tensor, tuple[th.Tensor, th.Tensor]]:
    """``RecurrentActorCriticPolicy._process_sequence`` of sb3-contrib (same arguments, same outputs): the LSTM
    over ``n_seq`` padded sequences, its state reset where an episode starts.

    Why: sb3-contrib steps the LSTM one time step per call whenever any sequence of the minibatch starts an
    episode, which with METS's 50-step episodes is every minibatch: 50 calls forward and as many backward
    per LSTM. Its rollout buffer cuts the sequences at episode starts, so an episode can only start at a
    sequence's first step; then resetting the initial state there and one call over the whole sequence is the
    same computation (the outputs equal to the bit, the weights' gradients up to the rounding of their sums
    over steps; ``tests/test_ippo.py`` checks both). Any other layout goes the step-by-step way.
    """
    n_seq = lstm_states[0].shape[1]
    sequences = features.reshape((n_seq, -1, lstm.input_size)).swapaxes(0, 1)
    starts = episode_starts.reshape((n_seq, -1)).swapaxes(0, 1)
    if not th.all(starts[1:] == 0.0):
        from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy

        return RecurrentActorCriticPolicy._process_sequence(features, lstm_states, episode_starts, lstm)
    keep = (1.0 - starts[0]).view(1, n_seq, 1)
    output, lstm_states = lstm(sequences, (keep * lstm_states[0], keep * lstm_states[1]))
    return th.flatten(output.transpose(0, 1), start_dim=0, end_dim=1), lstm_states
