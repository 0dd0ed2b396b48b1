"""Diffusion-timestep conditioning: sinusoidal embedding, its MLP, and the per-layer stylization block.

The stylization block is the authors' code's AdaLN-style modulation (from MotionDiffuse): a branch's
output is layer-normalised, scaled and shifted by the timestep embedding, passed through SiLU and a
zero-initialised linear layer, so every residual branch starts switched off.
"""

from __future__ import annotations

import math
from typing import cast

import torch
from torch import Tensor, nn


def sinusoidal_embedding(positions: Tensor, dim: int, max_period: float = 10_000.0) -> Tensor:
    """Transformer sinusoids ``(..., dim)`` of (possibly fractional) ``positions`` ``(...)``.

    The first half of the channels are cosines, the second half sines (MDM / guided-diffusion order).
    """
    half = dim // 2
    freqs = torch.exp(-math.log(max_period) * torch.arange(half, dtype=torch.float32, device=positions.device) / half)
    args = positions.to(torch.float32)[..., None] * freqs
    emb = torch.cat([torch.cos(args), torch.sin(args)], dim=-1)
    if dim % 2:
        emb = torch.cat([emb, torch.zeros_like(emb[..., :1])], dim=-1)
    return emb


class TimestepEmbedder(nn.Module):
    """Diffusion step ``t`` ``(B,)`` -> embedding ``(B, time_dim)``: sinusoids, Linear, SiLU, Linear."""

    def __init__(self, freq_dim: int, time_dim: int):
        super().__init__()
        self.freq_dim = freq_dim
        self.mlp = nn.Sequential(nn.Linear(freq_dim, time_dim), nn.SiLU(), nn.Linear(time_dim, time_dim))

    def forward(self, t: Tensor) -> Tensor:
        weight = cast(nn.Linear, self.mlp[0]).weight
        return self.mlp(sinusoidal_embedding(t, self.freq_dim).to(weight.dtype))


class Stylization(nn.Module):
    """AdaLN-style modulation of a residual branch ``h`` ``(B, F, N, D)`` by the timestep embedding.

    ``out = W_o · dropout(SiLU(LN(h) · (1 + scale) + shift))`` with one ``(scale, shift)`` per body part
    and channel, computed from the timestep embedding, and ``W_o`` (shared by the parts) zero-initialised.
    """

    def __init__(self, num_parts: int, dim: int, time_dim: int, dropout: float = 0.0):
        super().__init__()
        self.num_parts, self.dim = num_parts, dim
        self.emb = nn.Linear(time_dim, 2 * num_parts * dim)
        self.norm = nn.LayerNorm(dim)
        self.dropout = nn.Dropout(dropout)
        self.out = nn.Linear(dim, dim)
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)

    def forward(self, h: Tensor, t_emb: Tensor) -> Tensor:
        scale, shift = self.emb(nn.functional.silu(t_emb)).view(-1, 1, 2, self.num_parts, self.dim).unbind(2)
        h = torch.addcmul(shift, self.norm(h), 1.0 + scale)
        return self.out(self.dropout(nn.functional.silu(h)))
