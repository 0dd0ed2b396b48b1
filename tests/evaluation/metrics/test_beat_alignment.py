from __future__ import annotations

import numpy as np
import pytest
import torch

from motioncraft.evaluation.metrics import (
    BeatAlignmentScore,
    beat_alignment_scores,
    beats_from_times,
    kinematic_beats,
)
from motioncraft.evaluation.metrics.beat_alignment import gaussian_smooth

PERIOD = 16  # frames between beats


def pulsed_motion(frames: int, first_beat: int, joints: int = 22) -> torch.Tensor:
    """Joints that move along x with speed 1.1 - cos(2 pi (t - first_beat) / PERIOD): slowest on the beats."""
    t = torch.arange(frames - 1, dtype=torch.float64)
    speed = 1.1 - torch.cos(2 * torch.pi * (t - first_beat) / PERIOD)
    x = torch.cat([torch.zeros(1, dtype=torch.float64), speed.cumsum(0)])
    pos = torch.zeros(1, frames, joints, 3, dtype=torch.float64)
    pos[..., 0] = x[None, :, None] + torch.arange(joints)[None, None, :]
    return pos


def music_on(frames: int, first_beat: int) -> torch.Tensor:
    beats = torch.zeros(1, frames, dtype=torch.bool)
    beats[0, first_beat::PERIOD] = True
    return beats


def test_minima_on_the_beats_score_far_above_half_a_period_off():
    beats = music_on(160, 8)
    on, scored = beat_alignment_scores(pulsed_motion(160, 8), beats)
    off, _ = beat_alignment_scores(pulsed_motion(160, 8 + PERIOD // 2), beats)
    assert scored.all()
    assert on.item() > 0.95
    assert off.item() < 0.05  # exp(-8^2 / 18) = 0.029


def test_kinematic_beats_match_scipy():
    ndimage = pytest.importorskip("scipy.ndimage")
    signal = pytest.importorskip("scipy.signal")
    g = torch.Generator().manual_seed(0)
    pos = torch.randn(1, 90, 5, 3, generator=g, dtype=torch.float64).cumsum(1)
    beats, valid = kinematic_beats(pos)
    vel = np.linalg.norm(np.diff(pos[0].numpy(), axis=0), axis=2).mean(1)
    expected = signal.argrelextrema(ndimage.gaussian_filter(vel, 5), np.less)[0]
    assert valid.all() and beats[0].nonzero().flatten().tolist() == expected.tolist()
    lengths = torch.tensor([89, 40])
    rows = torch.stack([torch.from_numpy(vel), torch.from_numpy(np.pad(vel[:40], (0, 49)))])
    smooth = gaussian_smooth(rows, lengths, 5.0)
    assert np.allclose(smooth[0].numpy(), ndimage.gaussian_filter(vel, 5))
    assert np.allclose(smooth[1, :40].numpy(), ndimage.gaussian_filter(vel[:40], 5))


def test_padding_does_not_change_a_sequence_score():
    pos = pulsed_motion(100, 4)
    beats = music_on(100, 6)
    alone, _ = beat_alignment_scores(pos, beats)
    padded_pos = torch.cat([pos, torch.randn(1, 30, 22, 3, dtype=torch.float64) * 50], dim=1)
    padded_beats = torch.cat([beats, torch.ones(1, 30, dtype=torch.bool)], dim=1)
    mask = torch.arange(130)[None] < 100
    padded, _ = beat_alignment_scores(padded_pos, padded_beats, mask)
    assert padded.item() == pytest.approx(alone.item(), rel=1e-12)


def test_beats_from_times():
    from_times = beats_from_times([[0.1, 0.3, 5.0]], num_frames=20)
    assert from_times[0].nonzero().flatten().tolist() == [3, 9]


def test_metric_averages_sequences_and_skips_those_without_beats():
    pos = torch.cat([pulsed_motion(96, 8), pulsed_motion(96, 0), pulsed_motion(96, 8)])
    beats = torch.cat([music_on(96, 8), music_on(96, 8), torch.zeros(1, 96, dtype=torch.bool)])
    metric = BeatAlignmentScore()
    metric.update(pos[:1], beats[:1])
    metric.update(pos[1:], beats[1:])
    out = metric.compute()
    scores, scored = beat_alignment_scores(pos, beats)
    assert scored.tolist() == [True, True, False]
    assert out["num_sequences"].item() == 2 and out["num_skipped"].item() == 1
    assert out["beat_align"].item() == pytest.approx(scores[:2].mean().item())


def test_all_smplx_joints_are_reduced_to_the_body():
    pos = pulsed_motion(96, 8, joints=55)
    pos[:, :, 22:] = torch.randn(1, 96, 33, 3, dtype=torch.float64) * 10  # fingers, face: noise
    metric = BeatAlignmentScore()
    metric.update(pos, music_on(96, 8))
    assert metric.compute()["beat_align"].item() > 0.95
