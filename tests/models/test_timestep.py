from __future__ import annotations

import torch

from motioncraft.models import Stylization, TimestepEmbedder, sinusoidal_embedding


def test_sinusoidal_embedding_layout() -> None:
    e = sinusoidal_embedding(torch.tensor([0.0, 1.0, 999.0]), 8)
    assert e.shape == (3, 8)
    torch.testing.assert_close(e[0], torch.tensor([1.0] * 4 + [0.0] * 4))
    torch.testing.assert_close(e[1, 0], torch.cos(torch.tensor(1.0)))
    torch.testing.assert_close(e[1, 4], torch.sin(torch.tensor(1.0)))
    assert sinusoidal_embedding(torch.arange(4), 7).shape == (4, 7)
    # integer and float steps agree; nearby steps differ
    torch.testing.assert_close(sinusoidal_embedding(torch.tensor([5]), 8), sinusoidal_embedding(torch.tensor([5.0]), 8))
    assert not torch.allclose(e[1], e[2])


def test_timestep_embedder_shape() -> None:
    assert TimestepEmbedder(16, 32)(torch.tensor([0, 500, 999])).shape == (3, 32)


def test_stylization_starts_at_zero_and_then_depends_on_t() -> None:
    torch.manual_seed(0)
    sty = Stylization(12, 8, time_dim=16)
    h = torch.randn(2, 5, 12, 8)
    t_emb = torch.randn(2, 16)
    assert torch.equal(sty(h, t_emb), torch.zeros_like(h))
    torch.nn.init.normal_(sty.out.weight)
    a = sty(h, t_emb)
    b = sty(h, torch.randn(2, 16))
    assert a.abs().sum() > 0 and not torch.allclose(a, b)
    # each (part, channel) has its own scale: two parts fed identical tokens get different outputs
    same = h.clone()
    same[:, :, 1] = same[:, :, 0]
    out = sty(same, t_emb)
    assert not torch.allclose(out[:, :, 0], out[:, :, 1])
