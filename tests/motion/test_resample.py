"""Rotation-correct resampling of (..., F, 322) motion tensors."""

from __future__ import annotations

import math

import pytest
import roma
import torch

from motioncraft.motion import layout
from motioncraft.motion.resample import resample_motion, resampled_length

AXIS = torch.tensor([1.0, 2.0, 3.0], dtype=torch.float64) / math.sqrt(14.0)
THETA0, OMEGA = 2.6, 9.0  # rad, rad/s: crosses the ±π wrap within the first few frames
ROT_JOINTS = (0, 1, 21, 22, 25, 54)  # root, first/last body joint, jaw, first/last finger


def _canonical(theta: torch.Tensor) -> torch.Tensor:
    """Rotation vectors (norm <= π) of angles ``theta`` about AXIS, as a file would store them."""
    q = roma.rotvec_to_unitquat(theta[:, None] * AXIS)
    return roma.unitquat_to_rotvec(q, shortest_arc=True)


def _spinning_motion(num_frames: int, fps: float) -> torch.Tensor:
    t = torch.arange(num_frames, dtype=torch.float64) / fps
    data = torch.zeros(num_frames, layout.FRAME_DIM, dtype=torch.float64)
    rv = _canonical(THETA0 + OMEGA * t)
    for j in ROT_JOINTS:
        data[:, layout.joint_dims(j)] = rv
    data[:, layout.SLICES["trans"]] = torch.stack([t, -2 * t, 0.5 + 0 * t], dim=-1)
    data[:, layout.SLICES["face_expr"]] = 3 * t[:, None]
    data[:, layout.SLICES["betas"]] = 0.25
    return data.float()


@pytest.mark.parametrize(
    ("num_frames", "src", "dst", "expected"),
    [(121, 120, 30, 31), (100, 120, 30, 25), (61, 60, 30, 31), (21, 20, 30, 31), (40, 20, 30, 59), (7, 30, 30, 7)],
)
def test_frame_count_rule(num_frames: int, src: float, dst: float, expected: int) -> None:
    assert resampled_length(num_frames, src, dst) == expected
    out = resample_motion(torch.zeros(num_frames, layout.FRAME_DIM), src, dst)
    assert out.shape == (expected, layout.FRAME_DIM)
    # Last output time never passes the last source time.
    assert (expected - 1) / dst <= (num_frames - 1) / src + 1e-12 < expected / dst


def test_same_rate_is_a_bit_exact_copy() -> None:
    data = torch.randn(9, layout.FRAME_DIM)
    out = resample_motion(data, 30, 30.0)
    assert torch.equal(out, data) and out.data_ptr() != data.data_ptr()


@pytest.mark.parametrize(("src", "step"), [(120, 4), (60, 2)])
def test_integer_downsampling_picks_source_frames_exactly(src: int, step: int) -> None:
    data = torch.randn(2, 41, layout.FRAME_DIM)
    out = resample_motion(data, src, 30)
    assert torch.equal(out, data[:, ::step])


@pytest.mark.parametrize(("src", "dst"), [(20, 30), (30, 60), (60, 30), (120, 30), (30, 24)])
def test_rotation_across_pi_wrap_matches_analytic_rotation(src: float, dst: float) -> None:
    data = _spinning_motion(int(src) + 1, src)
    out = resample_motion(data, src, dst)
    t = torch.arange(out.shape[0], dtype=torch.float64) / dst
    truth = _canonical(THETA0 + OMEGA * t)
    for j in ROT_JOINTS:
        err = roma.rotvec_geodesic_distance(out[:, layout.joint_dims(j)].double(), truth)
        assert err.max() < 1e-5, (j, err.max())
    # Linear channels are interpolated linearly (exact for linear signals).
    torch.testing.assert_close(out[:, 309].double(), t, atol=1e-5, rtol=0)
    torch.testing.assert_close(out[:, 159].double(), 3 * t, atol=1e-5, rtol=0)
    assert (out[:, layout.SLICES["betas"]] == 0.25).all()


def test_linear_interpolation_of_axis_angle_would_fail_the_wrap_test() -> None:
    # Guards the test above: naive lerp of rotation vectors is far off near ±π.
    src, dst = 20, 30
    data = _spinning_motion(21, src).double()
    pos = torch.arange(31, dtype=torch.float64) * src / dst
    i0 = pos.floor().long().clamp(max=20)
    i1 = (i0 + 1).clamp(max=20)
    w = (pos - i0)[:, None]
    naive = torch.lerp(data[i0, 0:3], data[i1, 0:3], w)
    truth = _canonical(THETA0 + OMEGA * pos / src)
    assert roma.rotvec_geodesic_distance(naive, truth).max() > 1.0
    ours = resample_motion(data.float(), src, dst)[:, 0:3].double()
    assert roma.rotvec_geodesic_distance(ours, truth).max() < 1e-5


def test_batched_input_matches_per_item_and_keeps_dtype() -> None:
    data = torch.randn(2, 3, 17, layout.FRAME_DIM)
    out = resample_motion(data, 20, 30)
    assert out.shape == (2, 3, 25, layout.FRAME_DIM) and out.dtype == torch.float32
    torch.testing.assert_close(out[1, 2], resample_motion(data[1, 2], 20, 30))
    # 20 -> 30: every third output frame lands on a source frame and is copied bit-exactly.
    assert torch.equal(out[..., ::3, :], data[..., ::2, :])


def test_single_frame_and_bad_arguments() -> None:
    one = torch.randn(1, layout.FRAME_DIM)
    assert torch.equal(resample_motion(one, 120, 30), one)
    with pytest.raises(ValueError, match="322"):
        resample_motion(torch.zeros(4, 321), 30, 20)
    with pytest.raises(ValueError, match="src_fps"):
        resample_motion(one, 0, 30)
    with pytest.raises(ValueError, match="dst_fps"):
        resample_motion(one, 30, float("nan"))
    with pytest.raises(ValueError, match="0 frames"):
        resample_motion(torch.zeros(0, layout.FRAME_DIM), 30, 20)


def test_resampling_makes_no_float64_tensor_on_the_device(float64_off_cpu):
    # 7fcffa7 interpolated in float64 on the motion's device (MPS has no float64); now it copies to the CPU
    data = torch.zeros(9, layout.FRAME_DIM, device="meta")
    with float64_off_cpu() as seen, pytest.raises(NotImplementedError, match="meta tensor"):
        resample_motion(data, 120.0, 30.0)  # a meta tensor has no values to copy to the CPU: it stops there
    assert seen == []
