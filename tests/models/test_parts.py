from __future__ import annotations

import pytest
import torch

from motioncraft.models import PartDecoder, PartEncoder
from motioncraft.motion.layout import FRAME_DIM, PARTS, part


def _offsets() -> list[int]:
    out, start = [], 0
    for p in PARTS:
        out.append(start)
        start += p.dim
    return out


def test_encoder_matches_one_linear_per_part() -> None:
    torch.manual_seed(0)
    enc = PartEncoder(8)
    x = torch.randn(2, 3, FRAME_DIM)
    h = enc(x)
    assert h.shape == (2, 3, 12, 8)
    for i, (p, start) in enumerate(zip(PARTS, _offsets(), strict=True)):
        w = enc.weight[start : start + p.dim]  # (part.dim, D)
        expected = x[..., list(p.dims)] @ w + enc.bias[i]
        torch.testing.assert_close(h[:, :, i], expected, rtol=1e-5, atol=1e-5)


def test_encoder_part_sees_only_its_own_values() -> None:
    torch.manual_seed(0)
    enc = PartEncoder(8)
    x = torch.randn(1, 2, FRAME_DIM)
    y = x.clone()
    y[..., list(part("left_hand").dims)] += 5.0
    changed = (enc(x) - enc(y)).abs().amax(dim=(0, 1, 3)) > 0
    assert changed.tolist() == [p.name in ("left_hand", "global") for p in PARTS]


def test_decoder_averages_each_part_with_the_global_token() -> None:
    torch.manual_seed(0)
    dec = PartDecoder(8)
    h = torch.randn(2, 3, 12, 8)
    out = dec(h)
    assert out.shape == (2, 3, FRAME_DIM)
    own = torch.zeros(2, 3, FRAME_DIM)
    glob = torch.zeros(2, 3, FRAME_DIM)
    for i, (p, start) in enumerate(zip(PARTS, _offsets(), strict=True)):
        rows = slice(start, start + p.dim)
        decoded = h[:, :, i] @ dec.weight[rows].t() + dec.bias[rows]
        (glob if p.name == "global" else own)[..., list(p.dims)] = decoded
    torch.testing.assert_close(out, (own + glob) / 2, rtol=1e-5, atol=1e-5)


def test_packed_parameters_have_no_padding() -> None:
    total = sum(p.dim for p in PARTS)
    assert total == 2 * FRAME_DIM
    assert PartEncoder(4).weight.shape == (total, 4)
    assert PartDecoder(4).bias.shape == (total,)


@pytest.mark.parametrize("module", [PartEncoder, PartDecoder])
def test_part_masks_select_only_the_named_parts(module: type) -> None:
    m = module(4)
    masks = m.part_masks(["left_hand", "face"])
    assert set(masks) == {name for name, _ in m.named_parameters()}
    expected_rows = part("left_hand").dim + part("face").dim
    assert int(masks["weight"][:, 0].sum()) == expected_rows
    assert masks["weight"].shape == m.weight.shape and masks["bias"].shape == m.bias.shape
    with pytest.raises(KeyError, match="unknown body part"):
        m.part_masks(["tail"])


def test_gradients_reach_every_packed_row() -> None:
    enc, dec = PartEncoder(4), PartDecoder(4)
    dec(enc(torch.randn(2, 5, FRAME_DIM))).square().sum().backward()
    for p in (enc.weight, enc.bias, dec.weight, dec.bias):
        assert p.grad is not None and bool((p.grad.abs().sum(dim=-1) > 0).all() if p.dim() > 1 else (p.grad != 0).all())


def test_wrong_shapes_are_refused() -> None:
    with pytest.raises(ValueError, match="322"):
        PartEncoder(4)(torch.randn(2, 5, 321))
    with pytest.raises(ValueError, match="part tokens"):
        PartDecoder(4)(torch.randn(2, 5, 12, 5))
