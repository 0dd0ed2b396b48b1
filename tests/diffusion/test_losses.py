"""Known answers of the auxiliary losses on a predicted x0 window."""

from __future__ import annotations

import pytest
import torch

from motioncraft.diffusion.losses import (
    acceleration_loss,
    difference_loss,
    snr_weights,
    value_weights,
    velocity_loss,
)
from motioncraft.errors import ConfigError
from motioncraft.motion.layout import FRAME_DIM, SLICES


def _jitter(dim: int, frames: int = 9, size: float = 0.5) -> tuple[torch.Tensor, torch.Tensor]:
    """A target at rest and a prediction whose value ``dim`` alternates ±size from frame to frame."""
    target = torch.zeros(1, frames, FRAME_DIM)
    pred = target.clone()
    pred[0, :, dim] = size * (-1.0) ** torch.arange(frames)
    return pred, target


def test_velocity_loss_prices_frame_to_frame_jitter():
    pred, target = _jitter(310)
    # every difference of value 310 is ±1 (squared 1), all others 0: the mean over 8 x 322 entries
    assert float(velocity_loss(pred, target)) == pytest.approx(1.0 / FRAME_DIM)
    # a constant offset is no velocity error
    assert float(velocity_loss(target + 0.3, target)) == 0.0


def test_velocity_loss_weights_multiply_only_the_named_values():
    pred, target = _jitter(310)
    plain = float(velocity_loss(pred, target))
    trans = value_weights({"trans": 100.0})
    assert float(velocity_loss(pred, target, weights=trans)) == pytest.approx(100 * plain)
    # the same weight elsewhere leaves this error priced as before (the mean is not renormalised)
    hands = value_weights({"pose_hand": 100.0})
    assert float(velocity_loss(pred, target, weights=hands)) == pytest.approx(plain)
    assert SLICES["trans"].start <= 310 < SLICES["trans"].stop
    with pytest.raises(ValueError, match="weights"):
        velocity_loss(pred, target, weights=torch.ones(3))
    with pytest.raises(ConfigError, match="unknown loss weight name"):
        value_weights({"height": 2.0})


def test_the_root_height_and_ground_plane_are_weighed_apart():
    start = SLICES["trans"].start
    w = value_weights({"trans": 10.0, "root_height": 100.0})
    assert w is not None
    assert w[start].item() == w[start + 2].item() == 10.0 and w[start + 1].item() == 100.0
    assert int((w != 1).sum()) == 3
    ground = value_weights({"root_ground": 5.0})
    assert ground is not None and ground[[start, start + 2]].tolist() == [5.0, 5.0] and ground[start + 1] == 1.0
    pred, target = _jitter(start + 1)  # a bobbing height
    plain = float(velocity_loss(pred, target))
    assert float(velocity_loss(pred, target, weights=w)) == pytest.approx(100 * plain)
    assert float(velocity_loss(pred, target, weights=ground)) == pytest.approx(plain)


def test_velocity_loss_ignores_masked_frames_and_values():
    pred, target = _jitter(310)
    dims = torch.ones(FRAME_DIM, dtype=torch.bool)
    dims[310] = False
    assert float(velocity_loss(pred, target, dims)) == 0.0
    frames = torch.zeros(1, 9, dtype=torch.bool)
    frames[0, :2] = True  # one difference counts
    assert float(velocity_loss(pred, target, None, frames)) == pytest.approx(1.0 / FRAME_DIM)


def test_acceleration_loss_prices_jitter_more_and_slow_motion_less_than_the_velocity_loss():
    pred, target = _jitter(310)
    # second differences of ±0.5 alternation are ±2 (squared 4) over 7 x 322 entries
    assert float(acceleration_loss(pred, target)) == pytest.approx(4.0 / FRAME_DIM)
    # a constant velocity is no acceleration error
    ramp = target.clone()
    ramp[0, :, 310] = 0.1 * torch.arange(9.0)
    assert float(acceleration_loss(ramp, target)) == pytest.approx(0.0, abs=1e-12)
    assert float(velocity_loss(ramp, target)) > 0
    # a slow error: one sine period over 40 frames costs the second difference far less than the first
    slow = torch.zeros(1, 40, FRAME_DIM)
    slow[0, :, 310] = torch.sin(torch.arange(40.0) * 2 * torch.pi / 40)
    zero = torch.zeros_like(slow)
    assert float(acceleration_loss(slow, zero)) < 0.05 * float(velocity_loss(slow, zero))


def test_acceleration_loss_counts_only_three_real_frames_in_a_row():
    pred, target = _jitter(310)
    frames = torch.zeros(1, 9, dtype=torch.bool)
    frames[0, :2] = True  # two real frames: no second difference
    assert float(acceleration_loss(pred, target, None, frames)) == 0.0
    frames[0, 2] = True
    frames[0, 4:7] = True  # frames 0-2 and 4-6: two second differences count
    assert float(acceleration_loss(pred, target, None, frames)) == pytest.approx(4.0 / FRAME_DIM)
    dims = torch.ones(FRAME_DIM, dtype=torch.bool)
    dims[310] = False
    assert float(acceleration_loss(pred, target, dims)) == 0.0
    w = value_weights({"trans": 3.0})
    assert float(acceleration_loss(pred, target, weights=w)) == pytest.approx(12.0 / FRAME_DIM)
    assert float(acceleration_loss(pred[:, :2], target[:, :2])) == 0.0
    with pytest.raises(ValueError, match="order"):
        difference_loss(pred, target, 0)


def test_snr_weights_clamp_the_signal_to_noise_ratio():
    # ᾱ = 0.5 → SNR 1; 0.9 → 9; 0.99 → 99; 0.01 → 1/99 (clamped up to 1)
    alphas = torch.tensor([0.5, 0.9, 0.99, 0.01], dtype=torch.float64)
    t = torch.tensor([0, 1, 2, 3, 1])
    assert snr_weights(alphas, t, 5.0).tolist() == pytest.approx([1.0, 5.0, 5.0, 1.0, 5.0])
    assert snr_weights(alphas, t, 50).tolist() == pytest.approx([1.0, 9.0, 50.0, 1.0, 9.0])
    assert snr_weights(alphas, t, None) is None
    for bad in (0.5, True, "5", -1):
        with pytest.raises(ConfigError, match="snr_weight_max must be a number >= 1"):
            snr_weights(alphas, t, bad)
