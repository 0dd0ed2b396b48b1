"""MC-Attn: static skeleton graph + dynamic topology graph over body parts, temporal attention over frames.

All modules work on part tokens ``H (B, F, N, D)`` (N = 12 body parts, D = D_b). The block computes
``E = E_s + E_d + E_t`` from the pre-normalised input and adds it back through the timestep
stylization, then applies a feed-forward (or a mixture of experts) the same way.

Temporal patching (``temporal_patch = p``, the paper's appendix ablation): for the temporal attention
only, the ``p`` consecutive frame tokens of a part are concatenated (``p·D``) and projected to one
query/key/value token; attention runs over ``ceil(F / p)`` patch tokens (plus the text tokens), and each
output token is projected back to ``p·D`` and split over its ``p`` frames. Padded frames are zeroed
before merging; a patch is a valid key when any of its frames is valid. The graphs, feed-forward and
decoder keep the per-frame resolution. (The authors' code instead patched at the part encoder and ran
the whole network at patch resolution, keeping a patch only when all of its frames were valid.)
"""

from __future__ import annotations

from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from motioncraft.models.config import BackboneConfig
from motioncraft.models.moe import MixtureOfExperts
from motioncraft.models.timestep import Stylization
from motioncraft.motion.layout import NUM_PARTS


class TextContext(NamedTuple):
    """Text token states prepared once per forward pass and shared by every block.

    ``tokens`` ``(B, L, text_dim)``; ``mask`` ``(B, L)`` with True = real token, or None when all are real.
    """

    tokens: Tensor
    mask: Tensor | None


class StaticGraph(nn.Module):
    """``E_s = Â_s · (H W_s)``: a learned, input-independent ``N x N`` adjacency mixing parts within a frame.

    ``init="identity"`` (paper): ``Â_s = A_s``, initialised to the identity so each part starts connected
    only to itself. ``init="random_softmax"`` (authors' code): ``A_s ~ N(0, 1)``, ``Â_s = softmax(A_s)`` by row.
    """

    def __init__(self, num_parts: int, dim: int, init: str = "identity"):
        super().__init__()
        self.row_softmax = {"identity": False, "random_softmax": True}[init]
        start = torch.randn(num_parts, num_parts) if self.row_softmax else torch.eye(num_parts)
        self.adjacency = nn.Parameter(start)
        self.proj = nn.Linear(dim, dim)

    def graph(self) -> Tensor:
        """The effective adjacency ``Â_s`` (rows: receiving part, columns: sending part)."""
        return self.adjacency.softmax(dim=-1) if self.row_softmax else self.adjacency

    def forward(self, h: Tensor) -> Tensor:
        return torch.matmul(self.graph(), self.proj(h))


class DynamicGraph(nn.Module):
    """``E_d = A_d · H_d``: multi-head softmax attention among the N parts of each frame."""

    def __init__(self, dim: int, num_heads: int, dropout: float = 0.0):
        super().__init__()
        self.num_heads, self.dropout = num_heads, dropout
        self.qkv = nn.Linear(dim, 3 * dim)
        self.out = nn.Linear(dim, dim)

    def forward(self, h: Tensor) -> Tensor:
        b, f, n, d = h.shape
        q, k, v = self.qkv(h).view(b * f, n, 3, self.num_heads, d // self.num_heads).permute(2, 0, 3, 1, 4)
        y = F.scaled_dot_product_attention(q, k, v, dropout_p=self.dropout if self.training else 0.0)
        return self.out(y.transpose(1, 2).reshape(b, f, n, d))


class TemporalAttention(nn.Module):
    """``E_t``: per part, softmax attention over frames whose keys/values are [motion tokens ; text tokens].

    Batched as ``(B·N, heads, F, D/heads)`` with the text keys/values (one projection per block, shared
    by the parts, as in the paper's ``W^{K_text}, W^{V_text}``) expanded over the parts.
    """

    def __init__(self, dim: int, num_heads: int, text_dim: int | None, patch: int = 1, dropout: float = 0.0):
        super().__init__()
        self.dim, self.num_heads, self.patch, self.dropout = dim, num_heads, patch, dropout
        self.qkv = nn.Linear(patch * dim, 3 * dim)
        self.text_kv = nn.Linear(text_dim, 2 * dim) if text_dim is not None else None
        self.out = nn.Linear(dim, patch * dim)

    def forward(self, h: Tensor, text: TextContext | None = None, frame_mask: Tensor | None = None) -> Tensor:
        b, f, n, d = h.shape
        heads, dh, p = self.num_heads, d // self.num_heads, self.patch
        key_mask = frame_mask
        if p > 1:
            h, key_mask = _merge_frames(h, frame_mask, p)
        fp = h.shape[1]
        qkv = self.qkv(h)  # (B, Fp, N, 3D)
        text_kv = self.text_kv if text is not None else None
        length = text.tokens.shape[1] if text_kv is not None and text is not None else 0
        # keys/values of one part: its Fp motion tokens followed by the L text tokens, written once
        # into a (B, N, Fp + L, 2D) buffer whose layout SDPA reads in place (no cat, no permute copies)
        kv = qkv.new_empty(b, n, fp + length, 2 * d)
        kv[:, :, :fp] = qkv[..., d:].transpose(1, 2)
        if text_kv is not None and text is not None:
            kv[:, :, fp:] = text_kv(text.tokens)[:, None]
            if key_mask is not None or text.mask is not None:
                motion_keys = key_mask if key_mask is not None else h.new_ones(b, fp, dtype=torch.bool)
                text_keys = text.mask if text.mask is not None else h.new_ones(b, length, dtype=torch.bool)
                key_mask = torch.cat([motion_keys, text_keys], dim=1)
        kv = kv.view(b * n, fp + length, 2, heads, dh)
        q = qkv[..., :d].transpose(1, 2).reshape(b * n, fp, heads, dh)
        attn_mask = None
        if key_mask is not None:
            attn_mask = key_mask[:, None, None, :].expand(b, n, 1, fp + length).reshape(b * n, 1, 1, fp + length)
        y = F.scaled_dot_product_attention(
            q.transpose(1, 2),
            kv[:, :, 0].transpose(1, 2),
            kv[:, :, 1].transpose(1, 2),
            attn_mask=attn_mask,
            dropout_p=self.dropout if self.training else 0.0,
        )
        # SDPA's output is laid out (B·N, Fp, heads, dh): a free view as (B, N, Fp, D)
        y = self.out(y.transpose(1, 2).reshape(b, n, fp, d))  # (B, N, Fp, p·D)
        return y.view(b, n, fp * p, d)[:, :, :f].transpose(1, 2)


def _merge_frames(h: Tensor, frame_mask: Tensor | None, p: int) -> tuple[Tensor, Tensor | None]:
    """``(B, F, N, D)`` -> ``(B, ceil(F/p), N, p·D)`` patch tokens and their key mask."""
    b, f, n, d = h.shape
    if frame_mask is not None:
        h = h * frame_mask[:, :, None, None].to(h.dtype)
    pad = -f % p
    if pad:
        h = F.pad(h, (0, 0, 0, 0, 0, pad))
    fp = (f + pad) // p
    merged = h.view(b, fp, p, n, d).transpose(2, 3).reshape(b, fp, n, p * d)
    # without a frame mask every patch holds at least one real frame (the zero padding is < p frames)
    mask = None if frame_mask is None else F.pad(frame_mask, (0, pad), value=False).view(b, fp, p).any(dim=-1)
    return merged, mask


class PartFeedForward(nn.Module):
    """Position-wise feed-forward on part tokens: one MLP per part (authors' code) or one shared MLP."""

    def __init__(self, num_parts: int, dim: int, hidden: int, dropout: float = 0.0, per_part: bool = True):
        super().__init__()
        self.per_part = per_part
        self.dropout = nn.Dropout(dropout)
        groups = num_parts if per_part else 1
        self.w1 = nn.Parameter(torch.empty(groups, dim, hidden))
        self.b1 = nn.Parameter(torch.empty(groups, hidden))
        self.w2 = nn.Parameter(torch.empty(groups, hidden, dim))
        self.b2 = nn.Parameter(torch.empty(groups, dim))
        for w, b, fan_in in ((self.w1, self.b1, dim), (self.w2, self.b2, hidden)):
            bound = fan_in**-0.5
            nn.init.uniform_(w, -bound, bound)
            nn.init.uniform_(b, -bound, bound)

    def forward(self, h: Tensor) -> Tensor:
        if not self.per_part:
            y = self.dropout(F.gelu(F.linear(h, self.w1[0].t(), self.b1[0])))
            return F.linear(y, self.w2[0].t(), self.b2[0])
        b, f, n, d = h.shape
        x = h.permute(2, 0, 1, 3).reshape(n, b * f, d)
        y = self.dropout(F.gelu(torch.baddbmm(self.b1[:, None], x, self.w1)))
        y = torch.baddbmm(self.b2[:, None], y, self.w2)
        return y.view(n, b, f, d).permute(1, 2, 0, 3)


class MCAttnBlock(nn.Module):
    """One MC-Attn layer: ``H += Sty(E_s + E_d + E_t)``, then ``H += Sty(FF(H))`` (pre-norm)."""

    def __init__(self, config: BackboneConfig):
        super().__init__()
        c, n, d = config, NUM_PARTS, config.part_dim
        self.norm_attn = nn.LayerNorm(d)
        self.static = StaticGraph(n, d, c.static_graph_init) if c.static_graph else None
        self.dynamic = DynamicGraph(d, c.num_heads, c.dropout) if c.dynamic_graph else None
        text_dim = c.text_dim if c.temporal_text else None
        self.temporal = TemporalAttention(d, c.num_heads, text_dim, c.temporal_patch, c.dropout)
        self.style_attn = Stylization(n, d, c.time_embed_dim, c.dropout)
        self.norm_ff = nn.LayerNorm(d)
        if c.moe_placement == "every":
            self.ff: nn.Module = MixtureOfExperts(d, c.expert_dim, c.num_experts, c.top_k, c.dropout)
        else:
            self.ff = PartFeedForward(n, d, c.ff_dim, c.dropout, per_part=c.part_ff)
        self.style_ff = Stylization(n, d, c.time_embed_dim, c.dropout)

    def forward(
        self, h: Tensor, t_emb: Tensor, text: TextContext | None = None, frame_mask: Tensor | None = None
    ) -> Tensor:
        x = self.norm_attn(h)
        e = self.temporal(x, text, frame_mask)
        if self.static is not None:
            e = e + self.static(x)
        if self.dynamic is not None:
            e = e + self.dynamic(x)
        h = h + self.style_attn(e, t_emb)
        x = self.norm_ff(h)
        y = self.ff(x, frame_mask) if isinstance(self.ff, MixtureOfExperts) else self.ff(x)
        return h + self.style_ff(y, t_emb)
