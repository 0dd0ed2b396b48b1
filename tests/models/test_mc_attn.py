from __future__ import annotations

import math

import pytest
import torch
import torch.nn.functional as F

from motioncraft.models import (
    DynamicGraph,
    MCAttnBlock,
    PartFeedForward,
    StaticGraph,
    TemporalAttention,
    TextContext,
)
from motioncraft.models.mc_attn import _merge_frames


def test_static_graph_starts_as_identity() -> None:
    g = StaticGraph(12, 8)
    assert torch.equal(g.graph(), torch.eye(12))
    h = torch.randn(2, 3, 12, 8)
    torch.testing.assert_close(g(h), g.proj(h))


def test_static_graph_code_variant_is_row_softmax_of_random() -> None:
    torch.manual_seed(0)
    g = StaticGraph(12, 8, init="random_softmax")
    a = g.graph()
    torch.testing.assert_close(a.sum(-1), torch.ones(12))
    assert not torch.allclose(a, torch.eye(12))
    h = torch.randn(1, 2, 12, 8)
    expected = torch.einsum("pq,bfqd->bfpd", a, g.proj(h))
    torch.testing.assert_close(g(h), expected)


def test_dynamic_graph_is_attention_among_the_parts_of_each_frame() -> None:
    torch.manual_seed(0)
    g = DynamicGraph(8, num_heads=1)
    h = torch.randn(1, 2, 12, 8)
    out = g(h)
    for frame in range(2):
        q, k, v = g.qkv(h[0, frame]).split(8, dim=-1)
        attn = (q @ k.t() / math.sqrt(8)).softmax(-1)
        torch.testing.assert_close(out[0, frame], g.out(attn @ v), rtol=1e-5, atol=1e-5)


def _reference_temporal(mod: TemporalAttention, h: torch.Tensor, text: torch.Tensor) -> torch.Tensor:
    """Single head, batch 1, no patching: the paper's softmax(Q [K_m; K_text]^T / sqrt(D)) [V_m; V_text]."""
    d = h.shape[-1]
    out = torch.empty_like(h)
    k_t, v_t = mod.text_kv(text[0]).split(d, dim=-1)
    for p in range(h.shape[2]):
        q, k, v = mod.qkv(h[0, :, p]).split(d, dim=-1)
        keys, values = torch.cat([k, k_t]), torch.cat([v, v_t])
        attn = (q @ keys.t() / math.sqrt(d)).softmax(-1)
        out[0, :, p] = mod.out(attn @ values)
    return out


def test_temporal_attention_matches_the_papers_formula() -> None:
    torch.manual_seed(0)
    mod = TemporalAttention(8, num_heads=1, text_dim=6)
    h, text = torch.randn(1, 5, 12, 8), torch.randn(1, 3, 6)
    out = mod(h, TextContext(text, None))
    torch.testing.assert_close(out, _reference_temporal(mod, h, text), rtol=1e-5, atol=1e-5)


def test_masked_text_tokens_are_ignored_and_all_masked_text_is_finite() -> None:
    torch.manual_seed(0)
    mod = TemporalAttention(8, num_heads=2, text_dim=6)
    h, text = torch.randn(2, 5, 12, 8), torch.randn(2, 3, 6)
    ref = mod(h, TextContext(text, None))
    junk = torch.cat([text, 100 * torch.randn(2, 4, 6)], dim=1)
    mask = torch.tensor([[True] * 3 + [False] * 4] * 2)
    torch.testing.assert_close(mod(h, TextContext(junk, mask)), ref, rtol=1e-6, atol=1e-6)
    # unconditional: every text token masked -> attention over the motion keys only, never NaN
    uncond = mod(h, TextContext(text, torch.zeros(2, 3, dtype=torch.bool)))
    assert torch.isfinite(uncond).all()
    torch.testing.assert_close(uncond, mod(h, None), rtol=1e-6, atol=1e-6)
    assert not torch.allclose(uncond, ref)


def test_merge_frames_zeroes_padding_and_masks_empty_patches() -> None:
    h = torch.arange(2 * 5 * 12 * 1, dtype=torch.float32).view(2, 5, 12, 1) + 1
    mask = torch.tensor([[True] * 5, [True, True, True, False, False]])
    merged, patch_mask = _merge_frames(h, mask, 2)
    assert merged.shape == (2, 3, 12, 2)
    assert patch_mask.tolist() == [[True, True, True], [True, True, False]]
    torch.testing.assert_close(merged[0, 0, :, 0], h[0, 0, :, 0])  # frame 0 then frame 1 of the patch
    torch.testing.assert_close(merged[0, 0, :, 1], h[0, 1, :, 0])
    assert (merged[1, 1, :, 1] == 0).all() and (merged[0, 2, :, 1] == 0).all()  # padded frame / tail padding


def test_one_patch_over_the_whole_clip_is_a_linear_map_of_the_concatenated_frames() -> None:
    """With a single patch token and no text, softmax over one key is 1: E_t = W_o W_v [h_0; ...; h_3]."""
    torch.manual_seed(0)
    mod = TemporalAttention(4, num_heads=1, text_dim=None, patch=4)
    h = torch.randn(1, 4, 12, 4)
    out = mod(h)
    concat = h[0].permute(1, 0, 2).reshape(12, 16)  # per part: frames in order
    v = F.linear(concat, mod.qkv.weight[8:], mod.qkv.bias[8:])
    expected = mod.out(v).view(12, 4, 4).permute(1, 0, 2)
    torch.testing.assert_close(out[0], expected, rtol=1e-5, atol=1e-5)


def test_per_part_feed_forward_uses_separate_weights() -> None:
    torch.manual_seed(0)
    ff = PartFeedForward(12, 4, 8, per_part=True)
    h = torch.randn(2, 3, 12, 4)
    out = ff(h)
    for p in (0, 11):
        expected = F.gelu(h[:, :, p] @ ff.w1[p] + ff.b1[p]) @ ff.w2[p] + ff.b2[p]
        torch.testing.assert_close(out[:, :, p], expected, rtol=1e-5, atol=1e-5)
    assert PartFeedForward(12, 4, 8, per_part=False).w1.shape[0] == 1


def _block_inputs(make_config, **overrides):
    config = make_config(**overrides)
    gen = torch.Generator().manual_seed(0)
    h = torch.randn(2, 6, 12, config.part_dim, generator=gen)
    t_emb = torch.randn(2, config.time_embed_dim, generator=gen)
    text = TextContext(torch.randn(2, 3, config.text_dim, generator=gen), None)
    return config, h, t_emb, text


@pytest.mark.parametrize(("switch", "module"), [("dynamic_graph", "dynamic"), ("static_graph", "static")])
def test_switching_a_graph_off_removes_exactly_that_term(make_config, randomize, switch, module) -> None:
    config, h, t_emb, text = _block_inputs(make_config)
    torch.manual_seed(0)
    full = randomize(MCAttnBlock(config)).eval()
    reduced = MCAttnBlock(config.replace(**{switch: False})).eval()
    assert getattr(reduced, module) is None
    assert not any(name.startswith(module + ".") for name, _ in reduced.named_parameters())
    term = getattr(full, module)
    n_term = sum(p.numel() for p in term.parameters())
    assert sum(p.numel() for p in full.parameters()) - sum(p.numel() for p in reduced.parameters()) == n_term
    missing, unexpected = reduced.load_state_dict(full.state_dict(), strict=False)
    assert not missing and unexpected and all(k.startswith(module + ".") for k in unexpected)

    with torch.no_grad():
        with_term = full(h, t_emb, text)
        without = reduced(h, t_emb, text)
        assert not torch.allclose(with_term, without, atol=1e-4)  # the term matters ...
        term.forward = lambda x: torch.zeros_like(x)  # ... and is the only difference
        torch.testing.assert_close(full(h, t_emb, text), without, rtol=1e-6, atol=1e-6)


def test_switching_temporal_text_off_removes_the_text_keys(make_config, randomize) -> None:
    config, h, t_emb, text = _block_inputs(make_config)
    full = randomize(MCAttnBlock(config)).eval()
    reduced = MCAttnBlock(config.replace(temporal_text=False)).eval()
    assert reduced.temporal.text_kv is None
    _, unexpected = reduced.load_state_dict(full.state_dict(), strict=False)
    assert sorted(unexpected) == ["temporal.text_kv.bias", "temporal.text_kv.weight"]
    with torch.no_grad():
        assert not torch.allclose(full(h, t_emb, text), reduced(h, t_emb, text), atol=1e-4)
        torch.testing.assert_close(full(h, t_emb, None), reduced(h, t_emb, text), rtol=1e-6, atol=1e-6)


def test_block_starts_as_identity_because_the_gates_are_zero(make_config) -> None:
    config, h, t_emb, text = _block_inputs(make_config)
    block = MCAttnBlock(config)
    torch.testing.assert_close(block(h, t_emb, text), h)


def test_moe_every_layer_replaces_the_feed_forward(make_config) -> None:
    from motioncraft.models import MixtureOfExperts

    block = MCAttnBlock(make_config(moe_placement="every"))
    assert isinstance(block.ff, MixtureOfExperts)
    assert isinstance(MCAttnBlock(make_config()).ff, PartFeedForward)
