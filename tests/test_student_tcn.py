"""The TCN history encoder's block sizes against the paper's table (T, T, T/2, T/2, T/4, T/4, T/8)."""

from __future__ import annotations

import torch

from trainers.student.tcn import BLOCKS, TCNEncoder, output_lengths


def test_block_sizes_match_the_table():
    assert BLOCKS == ((1, 1), (2, 1), (1, 2), (2, 1), (1, 4), (2, 1))
    assert output_lengths(100) == [100, 50, 50, 25, 25, 13]  # T, T/2, T/2, T/4, T/4, ceil(T/8)
    enc = TCNEncoder(num_obs=42, latent_dim=16, history=100)
    outs = enc.block_outputs(torch.zeros(3, 100, 42))
    assert [tuple(o.shape) for o in outs] == [(3, 32, L) for L in output_lengths(100)]
    assert all(c.kernel_size == (5,) and c.out_channels == 32 for c in enc.convs if isinstance(c, torch.nn.Conv1d))
    z = enc(torch.randn(3, 100, 42))
    assert z.shape == (3, 16)
    # LayerNorm output: zero mean, unit variance per sample (default affine init)
    torch.testing.assert_close(z.mean(1), torch.zeros(3), atol=1e-5, rtol=0)


def test_encoder_is_causal_in_content_not_order_free():
    enc = TCNEncoder(42, 16)
    h = torch.randn(1, 100, 42)
    h2 = h.clone()
    h2[0, 0] += 5.0  # the oldest observation changes the estimate: the whole window is seen
    assert not torch.allclose(enc(h), enc(h2))


def test_blocks_compute_their_conv1d_modules_convolutions():
    # each block runs as a one-row 2D convolution (module doc); its result is the nn.Conv1d module's own, block by
    # block (stride, dilation and "same" padding carried over), up to float32 rounding of the reordered sums
    torch.manual_seed(0)
    enc = TCNEncoder(42, 16, 100)
    h = torch.randn(5, 100, 42)
    with torch.no_grad():
        x, expected = h.transpose(1, 2), []
        for k in range(0, len(enc.convs), 2):
            x = enc.convs[k + 1](enc.convs[k](x))
            expected.append(x)
        for got, want in zip(enc.block_outputs(h), expected):
            torch.testing.assert_close(got, want, atol=1e-5, rtol=1e-5)
        torch.testing.assert_close(enc(h), enc.head(expected[-1].flatten(1)), atol=1e-5, rtol=1e-5)
