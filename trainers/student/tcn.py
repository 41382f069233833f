"""The student's history encoder: a temporal convolutional network (the paper's architecture table).

Input h_t: the last T = 100 observations, (B, T, n_o). Six 1D conv blocks (kernel 5, 32 filters, ELU)
with (stride, dilation) = (1,1), (2,1), (1,2), (2,1), (1,4), (2,1), so the time axis goes
T -> T -> T/2 -> T/2 -> T/4 -> T/4 -> T/8 (100 -> 100 -> 50 -> 50 -> 25 -> 25 -> 13). Padding keeps
"same" lengths: each block pads dilation * (kernel - 1) / 2 on both sides, so a stride-1 block keeps
its length and a stride-2 block gives ceil(L / 2). Then reshape (B, 32 * 13) + Linear + LayerNorm -> n_l.

Each block's parameters are an nn.Conv1d's; it is computed as the same convolution over a (B, C, 1, T) image
(F.conv2d with a 1 x kernel filter): the same sums, ~1.6x faster forward and backward through oneDNN on an AVX2
EPYC than conv1d's own path (BENCHMARKS.md, "The TCN as a 1-row 2D convolution").
"""

from __future__ import annotations

import math

import torch
import torch.nn as nn
import torch.nn.functional as F

KERNEL = 5
FILTERS = 32
BLOCKS: tuple[tuple[int, int], ...] = ((1, 1), (2, 1), (1, 2), (2, 1), (1, 4), (2, 1))  # (stride, dilation)


def output_lengths(T: int) -> list[int]:
    """Time length after each block for an input of length T."""
    out, L = [], T
    for stride, _ in BLOCKS:
        L = math.ceil(L / stride)
        out.append(L)
    return out


class TCNEncoder(nn.Module):
    """(B, T, n_o) observation history -> (B, n_l) latent estimate l_hat_t."""

    def __init__(self, num_obs: int, latent_dim: int, history: int = 100):
        super().__init__()
        self.num_obs, self.latent_dim, self.history = num_obs, latent_dim, history
        layers, channels = [], num_obs
        for stride, dilation in BLOCKS:
            layers += [nn.Conv1d(channels, FILTERS, KERNEL, stride=stride, dilation=dilation,
                                 padding=dilation * (KERNEL - 1) // 2), nn.ELU()]
            channels = FILTERS
        self.convs = nn.Sequential(*layers)
        self.flat = FILTERS * output_lengths(history)[-1]
        self.head = nn.Sequential(nn.Linear(self.flat, latent_dim), nn.LayerNorm(latent_dim))

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        return self.head(self.block_outputs(h)[-1].flatten(1))  # (B, 32, T/8) -> (B, n_l)

    def block_outputs(self, h: torch.Tensor) -> list[torch.Tensor]:
        """Every block's output (B, 32, L_k) for a history (B, T, n_o) (module doc: each block as a 2D convolution
        over one row)."""
        outs, x = [], h.transpose(1, 2).unsqueeze(2)  # (B, n_o, 1, T)
        for k in range(0, len(self.convs), 2):
            conv, activation = self.convs[k], self.convs[k + 1]
            x = activation(F.conv2d(x, conv.weight.unsqueeze(2), conv.bias, stride=(1, conv.stride[0]),
                                    padding=(0, conv.padding[0]), dilation=(1, conv.dilation[0])))
            outs.append(x.squeeze(2))
        return outs
