"""The optimised backbone against a plain, loop-per-part statement of its formulas.

The reference below is written from the module docstrings (README.md "Model", docs/design.md §3), not from
the fast code: one loop per body part, one per expert, explicit masked softmax. It reads the modules'
parameters by name, so a change of kernel, fusion or memory layout in ``motioncraft.models`` is checked
against the same unoptimised computation, on fixed-seed models with text padding, frame padding and
the mixture of experts on.

Tolerance: the fast path sums in a different order (fused GEMMs, SDPA's online softmax, batched
kernels), so results agree up to float32 rounding accumulated over the network's depth. Each block
adds a few ULPs per reduction of length <= 322 and LayerNorms rescale them; 2,048 float32 ULPs of the
output's largest magnitude (~2.4e-4 relative) stays far below what a real bug moves (a wrong mask,
part or expert changes outputs at the 1e-2 level and beyond).
"""

from __future__ import annotations

import math

import pytest
import torch
import torch.nn.functional as F
from torch import Tensor

from motioncraft.models import BackboneConfig, MotionCraftBackbone
from motioncraft.models.control_branch import ControlBranch
from motioncraft.models.controlled import ControlledModel
from motioncraft.models.text_to_motion import TextToMotionModel
from motioncraft.motion.layout import FRAME_DIM, PARTS
from motioncraft.testing.models import TINY_TEXT
from motioncraft.testing.numerics import assert_close_ulps
from motioncraft.text.encoder import TextCondition

ULPS = 2048


# -- the reference ------------------------------------------------------------------------------
def _layer_norm(x: Tensor, norm: torch.nn.LayerNorm) -> Tensor:
    mean = x.mean(-1, keepdim=True)
    var = x.var(-1, unbiased=False, keepdim=True)
    return (x - mean) / torch.sqrt(var + norm.eps) * norm.weight + norm.bias


def _attention(q: Tensor, k: Tensor, v: Tensor, key_mask: Tensor | None, heads: int) -> Tensor:
    """Softmax attention ``(S, Q, D)``, keys ``(S, K, D)``, mask ``(S, K)`` True = valid, ``heads`` heads."""
    s, nq, d = q.shape
    dh = d // heads
    out = []
    for i in range(heads):
        sl = slice(i * dh, (i + 1) * dh)
        scores = q[..., sl] @ k[..., sl].transpose(1, 2) / math.sqrt(dh)
        if key_mask is not None:
            scores = scores.masked_fill(~key_mask[:, None, :], float("-inf"))
        out.append(scores.softmax(-1) @ v[..., sl])
    return torch.cat(out, dim=-1)


def _stylization(sty, e: Tensor, t_emb: Tensor) -> Tensor:
    b, n, d = e.shape[0], sty.num_parts, sty.dim
    mod = F.linear(F.silu(t_emb), sty.emb.weight, sty.emb.bias).view(b, 2, n, d)
    scale, shift = mod[:, 0, None], mod[:, 1, None]
    y = F.silu(_layer_norm(e, sty.norm) * (1 + scale) + shift)
    return F.linear(y, sty.out.weight, sty.out.bias)


def _experts(moe, x: Tensor) -> Tensor:
    flat = x.reshape(-1, x.shape[-1])
    probs = F.linear(flat, moe.router.weight).softmax(-1)
    top_p, top_i = probs.topk(moe.top_k, dim=-1)
    mix = top_p / top_p.sum(-1, keepdim=True)
    out = torch.zeros_like(flat)
    for e in range(moe.num_experts):
        y = F.linear(F.gelu(flat @ moe.w1[e] + moe.b1[e]), moe.w2[e].t(), moe.b2[e])
        weight = (mix * (top_i == e)).sum(-1, keepdim=True)
        out = out + weight * y
    return out.view_as(x)


def _block(block, h: Tensor, t_emb: Tensor, text: Tensor | None, text_mask: Tensor | None, frame_mask) -> Tensor:
    b, f, n, d = h.shape
    x = _layer_norm(h, block.norm_attn)
    tmp = block.temporal
    heads = tmp.num_heads
    e = torch.zeros_like(x)
    for i in range(n):  # temporal attention of part i over its frames and the text tokens
        qkv = F.linear(x[:, :, i], tmp.qkv.weight, tmp.qkv.bias)
        q, k, v = qkv.split(d, dim=-1)
        mask = frame_mask if frame_mask is not None else torch.ones(b, f, dtype=torch.bool)
        if text is not None and tmp.text_kv is not None:
            tk, tv = F.linear(text, tmp.text_kv.weight, tmp.text_kv.bias).split(d, dim=-1)
            k, v = torch.cat([k, tk], 1), torch.cat([v, tv], 1)
            tm = text_mask if text_mask is not None else torch.ones(b, text.shape[1], dtype=torch.bool)
            mask = torch.cat([mask, tm], 1)
        y = _attention(q, k, v, mask, heads)
        e[:, :, i] = F.linear(y, tmp.out.weight, tmp.out.bias)
    if block.static is not None:
        proj = F.linear(x, block.static.proj.weight, block.static.proj.bias)
        e = e + torch.einsum("ij,bfjd->bfid", block.static.graph(), proj)
    if block.dynamic is not None:
        dyn = block.dynamic
        qkv = F.linear(x, dyn.qkv.weight, dyn.qkv.bias).reshape(b * f, n, 3 * d)
        q, k, v = qkv.split(d, dim=-1)
        y = _attention(q, k, v, None, dyn.num_heads).view(b, f, n, d)
        e = e + F.linear(y, dyn.out.weight, dyn.out.bias)
    h = h + _stylization(block.style_attn, e, t_emb)
    x = _layer_norm(h, block.norm_ff)
    ff = block.ff
    if hasattr(ff, "router"):
        y = _experts(ff, x)
    else:
        y = torch.zeros_like(x)
        for i in range(n):
            g = i if ff.per_part else 0
            y[:, :, i] = F.gelu(x[:, :, i] @ ff.w1[g] + ff.b1[g]) @ ff.w2[g] + ff.b2[g]
    return h + _stylization(block.style_ff, y, t_emb)


def _embed(model: MotionCraftBackbone, x_t: Tensor, t: Tensor) -> tuple[Tensor, Tensor]:
    enc = model.encoder
    tokens = []
    offset = 0
    for i, p in enumerate(PARTS):  # part i reads only its own frame values
        rows = enc.weight[offset : offset + p.dim]
        offset += p.dim
        tokens.append(x_t[..., list(p.dims)] @ rows + enc.bias[i])
    h = torch.stack(tokens, dim=2) + model.part_embedding
    h = h + model.frame_embedding[: x_t.shape[1], None, :]
    return h, model.time_embed(t)


def _decode(model: MotionCraftBackbone, h: Tensor) -> Tensor:
    if model.moe is not None:
        h = h + _experts(model.moe, _layer_norm(h, model.moe_norm))
    h = _layer_norm(h, model.final_norm)
    dec = model.decoder
    out = torch.zeros(*h.shape[:2], FRAME_DIM)
    count = torch.zeros(FRAME_DIM)
    offset = 0
    for i, p in enumerate(PARTS):  # a value decoded by several parts is their average
        rows = slice(offset, offset + p.dim)
        offset += p.dim
        out[..., list(p.dims)] += h[:, :, i] @ dec.weight[rows].t() + dec.bias[rows]
        count[list(p.dims)] += 1
    return out / count


def reference_forward(model, x_t, t, text=None, text_mask=None, frame_mask=None, residuals=()) -> Tensor:
    h, t_emb = _embed(model, x_t, t)
    text = None if text is None else _layer_norm(text, model.text_norm)
    if text_mask is not None and not text_mask.any():
        text = None
    for i, block in enumerate(model.blocks):
        if i < len(residuals) and residuals[i] is not None:
            h = h + residuals[i]
        h = _block(block, h, t_emb, text, text_mask, frame_mask)
    return _decode(model, h)


def reference_branch(branch: ControlBranch, model, x_t, t, text, text_mask, features, frame_mask) -> list[Tensor]:
    h, t_emb = _embed(model, x_t, t)
    cond, _ = branch.condition(features, None, x_t.shape[1])
    x = h + cond
    text = _layer_norm(text, model.text_norm)
    out = []
    for block, bridge in zip(branch.blocks, branch.zero_projs, strict=True):
        x = _block(block, x, t_emb, text, text_mask, frame_mask)
        out.append(bridge(x) * branch.scale)
    return out


# -- fixtures -----------------------------------------------------------------------------------
def _randomised(model: torch.nn.Module, seed: int = 7) -> torch.nn.Module:
    """Every parameter random (gates, norms and biases included), so no term is switched off."""
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in model.parameters():
            p.copy_(p + torch.randn(p.shape, generator=gen) * 0.1)
    return model.eval()


def _inputs(b: int, f: int, length: int, text_dim: int, seed: int = 0) -> dict[str, Tensor]:
    gen = torch.Generator().manual_seed(seed)
    text_mask = torch.ones(b, length, dtype=torch.bool)
    text_mask[0, length // 2 :] = False  # padded caption
    text_mask[-1] = False  # an unconditional row, as guidance stacks it
    frame_mask = torch.ones(b, f, dtype=torch.bool)
    frame_mask[1, f - 3 :] = False
    return {
        "x_t": torch.randn(b, f, FRAME_DIM, generator=gen),
        "t": torch.randint(0, 1000, (b,), generator=gen),
        "text": torch.randn(b, length, text_dim, generator=gen),
        "text_mask": text_mask,
        "frame_mask": frame_mask,
    }


CONFIGS = {
    "tiny-test": {
        "num_layers": 2,
        "part_dim": 16,
        "ff_dim": 32,
        "num_heads": 2,
        "text_dim": 24,
        "max_frames": 32,
        "num_experts": 4,
    },
    "moe-every": {
        "num_layers": 2,
        "part_dim": 16,
        "ff_dim": 32,
        "num_heads": 1,
        "text_dim": 24,
        "max_frames": 32,
        "num_experts": 4,
        "moe_placement": "every",
        "static_graph_init": "random_softmax",
    },
    "shared-ff": {
        "num_layers": 1,
        "part_dim": 8,
        "ff_dim": 16,
        "num_heads": 2,
        "text_dim": 24,
        "max_frames": 32,
        "part_ff": False,
        "moe_placement": "none",
    },
    "default-tiny": {},
}


class _Features(torch.nn.Module):
    """A condition encoder that passes its features through (the branch's blocks are what is tested)."""

    def forward(self, features: Tensor, mask: Tensor | None, num_frames: int) -> Tensor:
        return features[:, :num_frames]


@pytest.mark.parametrize("name", list(CONFIGS))
def test_backbone_matches_the_loop_per_part_reference(name: str) -> None:
    torch.manual_seed(0)
    config = BackboneConfig.from_dict(CONFIGS[name])
    model = _randomised(MotionCraftBackbone(config))
    frames = 40 if name == "default-tiny" else 12
    inputs = _inputs(3, frames, 9, config.text_dim)
    with torch.no_grad():
        fast = model(**inputs)
        ref = reference_forward(model, **inputs)
    assert_close_ulps(fast, ref, ulps=ULPS)


def test_controlled_model_matches_the_reference_with_a_branch() -> None:
    torch.manual_seed(0)
    base = TextToMotionModel(BackboneConfig.from_dict(CONFIGS["tiny-test"]), dict(TINY_TEXT))
    branch = ControlBranch.from_backbone(base.backbone, _Features(), cond_dim=6, num_blocks=1, feature_rate=30.0)
    _randomised(base)
    _randomised(branch, seed=8)
    controlled = ControlledModel(base, {"speech": branch}).eval()
    inputs = _inputs(3, 12, 9, base.backbone.config.text_dim)
    features = torch.randn(3, 12, 6, generator=torch.Generator().manual_seed(3))
    text = TextCondition(inputs["text"], inputs["text_mask"])
    with torch.no_grad():
        fast = controlled(inputs["x_t"], inputs["t"], text, inputs["frame_mask"], {"speech": features})
        args = (inputs["x_t"], inputs["t"], inputs["text"], inputs["text_mask"])
        residuals = reference_branch(branch, base.backbone, *args, features, inputs["frame_mask"])
        ref = reference_forward(base.backbone, *args, inputs["frame_mask"], residuals)
    assert residuals[0].abs().max() > 1e-2  # the branch really contributes
    assert_close_ulps(fast, ref, ulps=ULPS)
