"""The model's view of a window: canonical frame and root velocity, checked against roma and known answers."""

from __future__ import annotations

import math

import pytest
import torch

from motioncraft.errors import ConfigError
from motioncraft.geometry.rotations import axis_angle_to_matrix
from motioncraft.motion.layout import FRAME_DIM, SLICES
from motioncraft.motion.representation import (
    Anchor,
    MotionRepresentation,
    heading,
    rotate_about_up,
    rotate_vectors_about_up,
)

# float64 reference math against roma: both sides are exact to a few ULPs of the angle (≈ 1e-15 rad)
TOL64 = {"rtol": 0.0, "atol": 1e-12}


def _yaw_matrix(yaw: torch.Tensor) -> torch.Tensor:
    zeros = torch.zeros_like(yaw)
    return axis_angle_to_matrix(torch.stack([zeros, yaw, zeros], dim=-1))


def _rotvecs(n: int, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    axis = torch.nn.functional.normalize(torch.randn(n, 3, generator=g, dtype=torch.float64), dim=-1)
    angle = torch.rand(n, 1, generator=g, dtype=torch.float64) * 3.1
    r = axis * angle
    r[:5] *= 1e-7  # near-identity rotations take the series branches
    return r


def test_rotate_about_up_matches_matrix_product():
    r = _rotvecs(500)
    yaw = torch.linspace(-math.pi, math.pi, 500, dtype=torch.float64)
    expected = _yaw_matrix(yaw) @ axis_angle_to_matrix(r)
    torch.testing.assert_close(axis_angle_to_matrix(rotate_about_up(r, yaw)), expected, **TOL64)


def test_heading_is_the_ground_plane_direction_of_the_forward_axis():
    r = _rotvecs(500, seed=1)
    forward = axis_angle_to_matrix(r)[..., :, 2]
    torch.testing.assert_close(heading(r), torch.atan2(forward[:, 0], forward[:, 2]), **TOL64)
    # known answers: facing +Z is 0, turned 90° left (about +Y) faces +X
    assert heading(torch.zeros(3, dtype=torch.float64)).item() == 0.0
    assert heading(torch.tensor([0.0, math.pi / 2, 0.0], dtype=torch.float64)).item() == pytest.approx(math.pi / 2)


def test_rotate_vectors_about_up():
    v = torch.randn(100, 3, dtype=torch.float64)
    yaw = torch.rand(100, dtype=torch.float64) * 6 - 3
    torch.testing.assert_close(rotate_vectors_about_up(v, yaw), (_yaw_matrix(yaw) @ v[..., None])[..., 0], **TOL64)


def _walk(batch: int = 3, frames: int = 60, *, dtype=torch.float64) -> torch.Tensor:
    """Windows that start anywhere, facing anywhere, and walk 2 cm a frame along their own forward axis."""
    g = torch.Generator().manual_seed(2)
    m = torch.randn(batch, frames, FRAME_DIM, generator=g, dtype=dtype) * 0.1
    yaw = torch.tensor([0.3, -2.0, 3.0], dtype=dtype)[:batch]
    m[..., SLICES["root_orient"]] = torch.stack([torch.zeros_like(yaw), yaw, torch.zeros_like(yaw)], -1)[:, None]
    forward = torch.stack([torch.sin(yaw), torch.zeros_like(yaw), torch.cos(yaw)], -1)
    start = torch.tensor([[4.0, 0.9, -1.0], [-3.0, 0.95, 2.0], [0.5, 0.85, 7.0]], dtype=dtype)[:batch]
    steps = torch.arange(frames, dtype=dtype)[None, :, None] * 0.02
    m[..., SLICES["trans"]] = start[:, None] + steps * forward[:, None]
    return m


@pytest.mark.parametrize("canonical", [False, True])
@pytest.mark.parametrize("root", ["absolute", "velocity"])
def test_encode_decode_round_trip(canonical, root):
    rep = MotionRepresentation(canonical=canonical, root=root)
    m = _walk()
    values, anchor = rep.encode(m)
    back = rep.decode(values, anchor)
    # compare rotations as matrices (axis-angle of the same rotation is not unique)
    torch.testing.assert_close(back[..., SLICES["trans"]], m[..., SLICES["trans"]], **TOL64)
    torch.testing.assert_close(axis_angle_to_matrix(back[..., :3]), axis_angle_to_matrix(m[..., :3]), **TOL64)
    others = [i for i in range(FRAME_DIM) if i not in (0, 1, 2, 309, 310, 311)]
    assert torch.equal(back[..., others], m[..., others])


def test_canonical_velocity_window_walks_forward_along_z():
    rep = MotionRepresentation(canonical=True, root="velocity")
    values, anchor = rep.encode(_walk())
    trans = values[..., SLICES["trans"]]
    torch.testing.assert_close(trans[:, 0, [0, 2]], torch.zeros(3, 2, dtype=torch.float64), **TOL64)
    # every later step is 2 cm straight ahead (+Z) whatever the window's world position and heading
    torch.testing.assert_close(trans[:, 1:, 2], torch.full((3, 59), 0.02, dtype=torch.float64), **TOL64)
    torch.testing.assert_close(trans[:, 1:, 0], torch.zeros(3, 59, dtype=torch.float64), **TOL64)
    torch.testing.assert_close(heading(values[:, 0, :3]), torch.zeros(3, dtype=torch.float64), **TOL64)
    torch.testing.assert_close(anchor.yaw, torch.tensor([0.3, -2.0, 3.0], dtype=torch.float64), **TOL64)


def test_decoding_at_another_anchor_continues_a_motion():
    """The known frames of an outpainting window, encoded at their own first frame, decode back in place."""
    rep = MotionRepresentation(canonical=True, root="velocity")
    m = _walk()
    tail = m[:, 40:]
    values, anchor = rep.encode(tail)
    torch.testing.assert_close(rep.decode(values, anchor)[..., SLICES["trans"]], tail[..., SLICES["trans"]], **TOL64)
    # the identity anchor is the origin facing +Z
    first = rep.decode(values, Anchor.identity(3, dtype=torch.float64))
    torch.testing.assert_close(first[:, 0, [309, 311]], torch.zeros(3, 2, dtype=torch.float64), **TOL64)


def test_identity_representation_is_the_identity_and_reads_old_configs():
    rep = MotionRepresentation.from_dict(None)
    assert rep.is_identity
    m = _walk()
    values, _ = rep.encode(m)
    assert values is m
    assert MotionRepresentation.from_dict(rep.to_dict()) == rep
    with pytest.raises(ConfigError, match="root encoding"):
        MotionRepresentation(root="quaternions")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="unknown motion representation field"):
        MotionRepresentation.from_dict({"canonical": True, "roots": "velocity"})


def test_float32_round_trip_within_float32_precision():
    rep = MotionRepresentation(canonical=True, root="velocity")
    m = _walk(dtype=torch.float32)
    values, anchor = rep.encode(m)
    back = rep.decode(values, anchor)
    # 60 summed float32 steps of metres: each add rounds at ~6e-8 m relative to ~8 m positions
    torch.testing.assert_close(back[..., SLICES["trans"]], m[..., SLICES["trans"]], rtol=0, atol=60 * 8 * 1.2e-7)
    torch.testing.assert_close(axis_angle_to_matrix(back[..., :3]), axis_angle_to_matrix(m[..., :3]), rtol=0, atol=1e-5)
