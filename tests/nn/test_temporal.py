"""Temporal condition encoders: frame alignment, per-frame norms, option/input checks and the encoder contract.

The contract tests run on a tiny local :class:`TemporalConvEncoder` and on the shipped speech and music
encoders when their plugins are installed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import pytest
import torch
from torch import nn
from torch.nn import functional as F

from motioncraft.errors import ConfigError
from motioncraft.nn import FrameGroupNorm, ResidualConv, TemporalConvEncoder
from motioncraft.nn.temporal import align_to_motion, check_encoder_inputs, default_motion_frames


class TinyEncoder(TemporalConvEncoder):
    """A linear input layer on the shared stack."""

    def __init__(
        self,
        feature_dim: int = 3,
        out_dim: int = 8,
        feature_rate: float = 30.0,
        motion_fps: float = 30.0,
        **options: object,
    ):
        defaults = {"hidden_dim": 16, "num_layers": 2, "kernel_size": 3, "groups": 4, "dropout": 0.0}
        options = {**defaults, **options}
        super().__init__(feature_dim, out_dim, feature_rate, motion_fps, **options)  # type: ignore[arg-type]

    def build_input(self, feature_dim: int, hidden_dim: int, kernel_size: int) -> None:
        self.inp = nn.Linear(feature_dim, hidden_dim)

    def embed(self, x: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
        return self.inp(x).transpose(1, 2) * valid


#: name -> (module:class or a local class, feature_dim, receptive field radius in frames with the defaults)
ENCODERS: dict[str, tuple[str | type[TemporalConvEncoder], int, int]] = {
    "tiny": (TinyEncoder, 3, 3),  # dilations 1, 2 of a 3-tap convolution
    "speech": ("motioncraft_speech.encoder:SpeechEncoder", 2, 32),  # about 2 s: a phrase's stress pattern
    "music": ("motioncraft_music.encoder:MusicEncoder", 35, 15),  # about a beat each side at 120 BPM
}


class Case(NamedTuple):
    make: Callable[..., TemporalConvEncoder]  # builds the encoder with a fixed seed, in eval mode
    dim: int
    radius: int


@pytest.fixture(params=sorted(ENCODERS))
def encoder(request) -> Case:
    ref, dim, radius = ENCODERS[request.param]
    if isinstance(ref, str):
        module, _, name = ref.partition(":")
        cls = getattr(pytest.importorskip(module), name)
    else:
        cls = ref

    def make(**options: object) -> TemporalConvEncoder:
        torch.manual_seed(0)
        return cls(**options).eval()

    return Case(make, dim, radius)


# ------------------------------------------------------------------------------------------------ alignment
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


def test_same_rate_crops_or_zero_pads_and_keeps_the_mask() -> None:
    h = torch.arange(1.0, 6.0).view(1, 1, 5)
    valid = torch.tensor([[1.0, 1.0, 1.0, 0.0, 0.0]])
    out, ok = align_to_motion(h, valid, 1.0, 7)
    assert out[0, 0].tolist() == [1.0, 2.0, 3.0, 4.0, 5.0, 0.0, 0.0]
    assert ok[0].tolist() == [True, True, True, False, False, False, False]
    out, ok = align_to_motion(h, valid, 1.0, 2)
    assert out[0, 0].tolist() == [1.0, 2.0] and ok.all()


@pytest.mark.parametrize(
    ("feature_rate", "length", "frames"),
    [(120.0, 97, 24), (120.0, 98, 25), (100.0, 97, 29), (50.0, 61, 37), (15.0, 31, 62), (30.0, 1, 1), (120.0, 1, 1)],
)
def test_default_motion_frames_is_round_t_times_fps_over_rate(feature_rate: float, length: int, frames: int) -> None:
    assert frames == max(1, math.floor(length * 30 / feature_rate + 0.5))
    assert default_motion_frames(length, feature_rate, 30.0) == frames


# ------------------------------------------------------------------------------------------------ layers
def test_frame_group_norm_never_mixes_frames() -> None:
    torch.manual_seed(0)
    norm = FrameGroupNorm(2, 4)
    x = torch.randn(2, 4, 9)
    bumped = x.clone()
    bumped[1, :, 5] = bumped[1, :, 5] * 10.0 + 3.0
    changed = (norm(bumped) - norm(x)).abs().amax(1) > 1e-6
    assert torch.nonzero(changed).tolist() == [[1, 5]]
    # each frame's groups are standardised on their own
    torch.testing.assert_close(norm(x)[0, :2, 3].mean(), torch.tensor(0.0), atol=1e-6, rtol=0)


def test_residual_conv_keeps_padded_frames_at_zero_and_ignores_them() -> None:
    torch.manual_seed(0)
    block = ResidualConv(4, 3, 2, 2, 0.0)
    x = torch.randn(1, 4, 12)
    valid = torch.ones(1, 1, 12)
    valid[..., 8:] = 0
    out = block(x, valid)
    assert out[..., 8:].abs().max() == 0
    noisy = x.clone()
    noisy[..., 8:] = 100.0
    torch.testing.assert_close(block(noisy, valid), out)


def test_the_input_layer_is_the_subclass_s() -> None:
    with pytest.raises(NotImplementedError, match="build_input"):
        TemporalConvEncoder(2, 4, 30.0, 30.0, hidden_dim=8, num_layers=1, kernel_size=3, groups=2, dropout=0.0)


# ------------------------------------------------------------------------------------------------ contract
@pytest.mark.parametrize("length", [1, 7, 64, 121])
def test_same_rate_keeps_every_frame(encoder, length: int) -> None:
    make, dim, _ = encoder
    out = make(out_dim=32)(torch.randn(2, length, dim))
    assert out.shape == (2, length, 32)


@pytest.mark.parametrize(
    ("feature_rate", "length", "frames"),
    [(120.0, 97, 24), (120.0, 98, 25), (100.0, 97, 29), (50.0, 61, 37), (15.0, 31, 62)],
)
def test_other_feature_rates_land_on_round_t_times_fps_over_rate(
    encoder, feature_rate: float, length: int, frames: int
) -> None:
    make, dim, _ = encoder
    out = make(feature_rate=feature_rate, out_dim=16)(torch.randn(3, length, dim))
    assert out.shape == (3, frames, 16)


def test_num_frames_crops_or_zero_pads_at_the_end(encoder) -> None:
    make, dim, _ = encoder
    enc = make(out_dim=8)
    x = torch.randn(1, 50, dim)
    full = enc(x)
    torch.testing.assert_close(enc(x, num_frames=30), full[:, :30])
    padded = enc(x, num_frames=70)
    torch.testing.assert_close(padded[:, :50], full)
    assert padded[:, 50:].abs().max() == 0


def test_padding_does_not_change_valid_frames_and_padded_frames_are_zero(encoder) -> None:
    make, dim, _ = encoder
    enc = make(out_dim=8)
    x = torch.randn(2, 90, dim)
    mask = torch.ones(2, 90, dtype=torch.bool)
    mask[1, 55:] = False
    out = enc(x, mask)
    torch.testing.assert_close(out[1, :55], enc(x[1:, :55])[0], atol=1e-5, rtol=1e-5)
    assert out[1, 55:].abs().max() == 0
    torch.testing.assert_close(out[0], enc(x[:1])[0], atol=1e-5, rtol=1e-5)


def test_gradients_reach_every_parameter_and_the_input(encoder) -> None:
    make, dim, _ = encoder
    enc = make(out_dim=16).train()
    x = torch.randn(2, 40, dim, requires_grad=True)
    enc(x).square().mean().backward()
    assert x.grad is not None and x.grad.abs().sum() > 0
    for name, param in enc.named_parameters():
        assert param.grad is not None and torch.isfinite(param.grad).all(), name
        assert param.grad.abs().sum() > 0, name


def test_receptive_field_is_local_so_windows_match_the_whole_recording(encoder) -> None:
    make, dim, r = encoder
    enc = make(out_dim=8)
    x = torch.randn(1, 200, dim)
    bumped = x.clone()
    bumped[0, 100] += 1.0
    changed = (enc(bumped) - enc(x)).abs().amax(-1)[0] > 0
    assert torch.nonzero(changed).flatten().tolist() == list(range(100 - r, 100 + r + 1))
    torch.testing.assert_close(enc(x[:, 60:140])[:, r : 80 - r], enc(x)[:, 60 + r : 140 - r])


def test_feature_stats_normalise_inputs_and_travel_in_the_state_dict(encoder) -> None:
    make, dim, _ = encoder
    enc = make()
    mean, std = torch.linspace(-1.0, 0.3, dim), torch.linspace(0.8, 0.2, dim)
    x = torch.randn(1, 20, dim)
    before = enc(x)
    enc.set_feature_stats(mean, std)
    torch.testing.assert_close(enc(x * std + mean), before, atol=1e-5, rtol=1e-5)
    state = enc.state_dict()
    torch.testing.assert_close(state["feature_std"], std)
    fresh = make()
    fresh.load_state_dict(state)
    torch.testing.assert_close(fresh.feature_mean, mean)


def test_bad_inputs_name_the_encoder_and_the_problem(encoder) -> None:
    make, dim, _ = encoder
    enc = make()
    name = type(enc).__name__
    wrong = dim + 1
    with pytest.raises(ValueError, match=rf"^{name} expects features of shape \(B, T, {dim}\), got \(1, 10, {wrong}\)"):
        enc(torch.randn(1, 10, wrong))
    with pytest.raises(ValueError, match="mask must have shape"):
        enc(torch.randn(1, 10, dim), torch.ones(1, 9))
    with pytest.raises(ValueError, match="num_frames"):
        enc(torch.randn(1, 10, dim), num_frames=0)
    with pytest.raises(ValueError, match="at least one feature frame"):
        enc(torch.randn(1, 0, dim))


def test_bad_options_are_config_errors(encoder) -> None:
    make, _, _ = encoder
    with pytest.raises(ConfigError, match="multiple of groups"):
        make(hidden_dim=100, groups=8)
    with pytest.raises(ConfigError, match="feature_rate"):
        make(feature_rate=0.0)
    with pytest.raises(ConfigError, match="odd"):
        make(kernel_size=4)
    with pytest.raises(ConfigError, match="num_layers must be a positive integer"):
        make(num_layers=0)


def test_input_check_returns_the_validity_as_floats() -> None:
    x = torch.randn(2, 4, 3, dtype=torch.float64)
    assert check_encoder_inputs("E", 3, x, None, None).tolist() == [[[1.0] * 4]] * 2
    mask = torch.tensor([[True, True, False, False], [True, False, False, False]])
    valid = check_encoder_inputs("E", 3, x, mask, 5)
    assert valid.dtype == torch.float64 and valid[:, 0].tolist() == mask.double().tolist()
    with pytest.raises(ValueError, match="^E: num_frames must be a positive integer, got True"):
        check_encoder_inputs("E", 3, x, None, True)


@pytest.mark.parametrize("ratio", [4.0, 1.6, 0.5])
def test_alignment_makes_no_float64_tensor_on_the_device(float64_off_cpu, ratio: float) -> None:
    # 7fcffa7 built the frame positions in float64 on the features' device (MPS has no float64)
    h = torch.zeros(2, 3, 40, device="meta")
    with float64_off_cpu() as seen:
        out, valid = align_to_motion(h, torch.ones(2, 40, device="meta"), ratio, 25)
    assert seen == [] and out.shape == (2, 3, 25) and out.dtype == torch.float32 and valid.dtype == torch.bool


def test_window_averages_match_a_float64_reference_over_long_recordings() -> None:
    # an hour at 120 Hz: direct float32 sums per window stay within float32 rounding of the exact means
    g = torch.Generator().manual_seed(0)
    n = 432_000
    h = torch.randn(1, 2, n, generator=g) + 100.0
    valid = (torch.rand(1, n, generator=g) > 0.1).float()
    out, ok = align_to_motion(h, valid, 4.0, n // 4)
    # ratio 4: motion frame f averages feature frames [4f - 2, 4f + 2) (clipped at 0): shift by 2, group by 4
    weight = F.pad(valid.double(), (2, 0))[..., :n].unflatten(-1, (-1, 4))
    values = F.pad(h.double() * valid.double()[:, None], (2, 0))[..., :n].unflatten(-1, (-1, 4))
    expected = values.sum(-1) / weight.sum(-1).clamp_min(1.0)[:, None]
    torch.testing.assert_close(out.double(), expected, rtol=4 * 2.0**-24, atol=0)  # a few float32 ULPs
    assert torch.equal(ok, weight.sum(-1) > 0.5)
