"""MusicEncoder: shapes and frame alignment at several rates and lengths, masking, gradients, size, errors."""

from __future__ import annotations

import math

import pytest
import torch
from motioncraft_music.encoder import MusicEncoder, align_to_motion

from motioncraft.errors import ConfigError


def make(**options: object) -> MusicEncoder:
    torch.manual_seed(0)
    return MusicEncoder(**options).eval()  # type: ignore[arg-type]


@pytest.mark.parametrize("length", [1, 7, 64, 121])
def test_same_rate_keeps_every_frame(length: int) -> None:
    out = make(out_dim=32)(torch.randn(2, length, 35))
    assert out.shape == (2, length, 32)


@pytest.mark.parametrize(
    ("feature_rate", "length", "frames"),
    [(120.0, 97, 24), (120.0, 98, 25), (100.0, 97, 29), (50.0, 61, 37), (15.0, 31, 62)],
)
def test_other_feature_rates_land_on_round_t_times_fps_over_rate(feature_rate: float, length: int, frames: int) -> None:
    assert frames == math.floor(length * 30 / feature_rate + 0.5)
    out = make(feature_rate=feature_rate, out_dim=16)(torch.randn(3, length, 35))
    assert out.shape == (3, frames, 16)


def test_num_frames_crops_or_zero_pads_at_the_end() -> None:
    enc = make(out_dim=8)
    x = torch.randn(1, 50, 35)
    full = enc(x)
    torch.testing.assert_close(enc(x, num_frames=30), full[:, :30])
    padded = enc(x, num_frames=70)
    torch.testing.assert_close(padded[:, :50], full)
    assert padded[:, 50:].abs().max() == 0


def test_padding_does_not_change_valid_frames_and_padded_frames_are_zero() -> None:
    enc = make(out_dim=8)
    x = torch.randn(2, 90, 35)
    mask = torch.ones(2, 90, dtype=torch.bool)
    mask[1, 55:] = False
    out = enc(x, mask)
    torch.testing.assert_close(out[1, :55], enc(x[1:, :55])[0], atol=1e-5, rtol=1e-5)
    assert out[1, 55:].abs().max() == 0
    torch.testing.assert_close(out[0], enc(x[:1])[0], atol=1e-5, rtol=1e-5)


def test_window_average_alignment_is_centred_on_each_motion_frame() -> None:
    # ratio 4: motion frame f averages feature frames [4f - 2, 4f + 2)
    h = torch.arange(16, dtype=torch.float32).view(1, 1, 16)
    out, valid = align_to_motion(h, torch.ones(1, 16), 4.0, 4)
    torch.testing.assert_close(out[0, 0], torch.tensor([0.5, 3.5, 7.5, 11.5]))
    assert valid.all()
    # invalid feature frames are left out of the averages; a window with none is invalid
    mask = torch.ones(1, 16)
    mask[0, 9:] = 0
    out, valid = align_to_motion(h, mask, 4.0, 5)
    torch.testing.assert_close(out[0, 0, :3], torch.tensor([0.5, 3.5, 7.0]))  # frames 6-8 only
    assert valid[0].tolist() == [True, True, True, False, False]


def test_interpolation_for_features_slower_than_motion() -> None:
    h = torch.tensor([[[0.0, 2.0, 4.0]]])
    out, valid = align_to_motion(h, torch.ones(1, 3), 0.5, 7)
    torch.testing.assert_close(out[0, 0, :6], torch.tensor([0.0, 1.0, 2.0, 3.0, 4.0, 4.0]))
    assert valid[0].tolist() == [True] * 6 + [False]


def test_gradients_reach_every_parameter_and_the_input() -> None:
    enc = MusicEncoder(out_dim=16).train()
    x = torch.randn(2, 40, 35, requires_grad=True)
    enc(x).square().mean().backward()
    assert x.grad is not None and x.grad.abs().sum() > 0
    for name, param in enc.named_parameters():
        assert param.grad is not None and torch.isfinite(param.grad).all(), name
        assert param.grad.abs().sum() > 0, name


def test_small_and_stats_in_state_dict() -> None:
    assert sum(p.numel() for p in MusicEncoder(out_dim=512).parameters()) < 500_000
    enc = MusicEncoder()
    enc.set_feature_stats(torch.linspace(-1.0, 0.3, 35), torch.linspace(0.8, 0.2, 35))
    state = enc.state_dict()
    torch.testing.assert_close(state["feature_std"], torch.linspace(0.8, 0.2, 35))
    fresh = MusicEncoder()
    fresh.load_state_dict(state)
    torch.testing.assert_close(fresh.feature_mean, torch.linspace(-1.0, 0.3, 35))


def test_errors() -> None:
    enc = make()
    with pytest.raises(ValueError, match=r"expects features of shape \(B, T, 35\), got \(1, 10, 2\)"):
        enc(torch.randn(1, 10, 2))
    with pytest.raises(ValueError, match="mask must have shape"):
        enc(torch.randn(1, 10, 35), torch.ones(1, 9))
    with pytest.raises(ValueError, match="num_frames"):
        enc(torch.randn(1, 10, 35), num_frames=0)
    with pytest.raises(ConfigError, match="multiple of groups"):
        MusicEncoder(hidden_dim=100, groups=8)
    with pytest.raises(ConfigError, match="feature_rate"):
        MusicEncoder(feature_rate=0.0)
    with pytest.raises(ConfigError, match="odd"):
        MusicEncoder(kernel_size=4)


def test_receptive_field_is_local_so_windows_match_the_whole_recording() -> None:
    enc = make(out_dim=8)
    x = torch.randn(1, 200, 35)
    bumped = x.clone()
    bumped[0, 100] += 1.0
    changed = (enc(bumped) - enc(x)).abs().amax(-1)[0] > 0
    assert torch.nonzero(changed).flatten().tolist() == list(range(85, 116))  # +-15 frames: about a beat each side
    torch.testing.assert_close(enc(x[:, 60:140])[:, 15:65], enc(x)[:, 75:125])
