"""Convolutional LSTM (Shi et al. 2015), the spatio-temporal part of the STEE critic (§3.2.1, Fig. 4).

Written by hand: neither PyTorch nor the SB3 family ships a ConvLSTM. A cell is an LSTM whose gates are
3 × 3 (by default) convolutions over [input, hidden] images, so its state is a pair of images (h, c).
"""

from __future__ import annotations

import torch as th
from torch import nn

__all__ = ["ConvLSTMCell", "ConvLSTM"]


class ConvLSTMCell(nn.Module):
    """One ConvLSTM layer's weights: one convolution over [input, h] gives the input, forget and output gates and
    the candidate memory, in that channel order (:meth:`ConvLSTM.forward` steps the layers).

    :param in_channels: channels of the input image
    :param hidden_channels: channels of h and c
    :param kernel_size: odd kernel size of the gate convolution ("same" padding)
    """

    def __init__(self, in_channels: int, hidden_channels: int, kernel_size: int = 3) -> None:
        super().__init__()
        if kernel_size % 2 != 1:
            raise ValueError(f"kernel_size={kernel_size} is invalid; allowed: an odd integer.")
        self.hidden_channels = hidden_channels
        self.gates = nn.Conv2d(in_channels + hidden_channels, 4 * hidden_channels, kernel_size, padding=kernel_size // 2)
        with th.no_grad():  # forget-gate bias 1: remember by default
            self.gates.bias.zero_()
            self.gates.bias[hidden_channels : 2 * hidden_channels].fill_(1.0)


class ConvLSTM(nn.Module):
    """A stack of ConvLSTM layers unrolled over time, with per-step state resets at episode starts.

    The state is one tensor ``(N, layers, 2, hidden, H, W)`` (h and c of every layer), so a rollout buffer
    can store it as one array.

    :param in_channels: channels of the input images
    :param hidden_channels: channels of each layer, e.g. (16, 16) for two layers
    :param kernel_size: gate kernel size
    """

    def __init__(self, in_channels: int, hidden_channels: tuple[int, ...] | list[int] = (16, 16), kernel_size: int = 3):
        super().__init__()
        hidden_channels = tuple(int(h) for h in hidden_channels)
        if len(hidden_channels) < 1 or len(set(hidden_channels)) != 1:
            raise ValueError(f"hidden_channels={hidden_channels} is invalid; allowed: one or more equal channel counts.")
        self.hidden = hidden_channels[0]
        self.n_layers = len(hidden_channels)
        ins = (in_channels,) + hidden_channels[:-1]
        self.cells = nn.ModuleList(ConvLSTMCell(i, h, kernel_size) for i, h in zip(ins, hidden_channels))

    def state_shape(self, height: int, width: int) -> tuple[int, ...]:
        """Shape of one sample's state."""
        return (self.n_layers, 2, self.hidden, height, width)

    def initial_state(self, n: int, height: int, width: int, device=None) -> th.Tensor:
        return th.zeros((n, *self.state_shape(height, width)), device=device)

    def forward(self, x: th.Tensor, state: th.Tensor, episode_starts: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Unroll over ``x`` of shape (T, N, C, H, W) from ``state`` (N, layers, 2, hidden, H, W).

        ``episode_starts`` (T, N): where 1, the state is zeroed before that step (a new episode). Returns the top
        layer's h at every step, (T, N, hidden, H, W), and the final state. Each step of each layer is the cell
        of Shi et al.: i, f, o = σ(gates), g = tanh(gates), c' = f·c + i·g, h' = o·tanh(c').

        Three savings of the per-operation cost, which dominates at these small images (the plain step-by-step
        form, in tests/test_critic_speedups.py, gives the same values; docs/PERFORMANCE.md, "Training
        throughput", what it saves):

        - the steps of ``x`` taken with one ``unbind`` (indexing ``x[t]`` makes autograd write each step's
          gradient into a zero-filled copy of the whole sequence: T such copies per backward pass);
        - the gates i, f, o through one sigmoid (they are consecutive channels of the cell's one convolution);
        - the state multiplied by the keep mask only at steps where an episode starts (elsewhere the mask is 1).
        """
        hs = [state[:, k, 0] for k in range(self.n_layers)]
        cs = [state[:, k, 1] for k in range(self.n_layers)]
        starts = episode_starts.float()
        outputs = []
        for t, inp in enumerate(x.unbind(0)):
            reset = bool(starts[t].any())
            keep = (1.0 - starts[t]).view(-1, 1, 1, 1)
            for k, cell in enumerate(self.cells):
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
