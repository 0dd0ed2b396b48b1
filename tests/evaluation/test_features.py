from __future__ import annotations

import math

import pytest
import torch

from motioncraft.evaluation.features import FEATURE_SETS, body_features, hand_features, motion_features
from motioncraft.geometry.rotations import axis_angle_to_matrix, compose_axis_angle
from motioncraft.motion.layout import FRAME_DIM, SLICES
from motioncraft.skeleton import rest_joints


def random_motion(batch: int = 2, frames: int = 30, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    t = torch.linspace(0, 1, frames)[None, :, None]
    motion = 0.3 * torch.sin(2 * math.pi * t * torch.rand(batch, 1, FRAME_DIM, generator=g) * 3)
    motion[..., SLICES["trans"]] = torch.cumsum(0.02 * torch.randn(batch, frames, 3, generator=g), dim=1)
    motion[..., SLICES["betas"]] = 0.0
    return motion.double()


def turned(motion: torch.Tensor, angle: float, shift: tuple[float, float]) -> torch.Tensor:
    """The same motion rotated by ``angle`` about the vertical axis and moved on the floor."""
    out = motion.clone()
    yaw = torch.tensor([0.0, angle, 0.0], dtype=motion.dtype)
    out[..., SLICES["root_orient"]] = compose_axis_angle(yaw.expand_as(motion[..., :3]), motion[..., :3])
    pelvis = rest_joints(dtype=motion.dtype)[0]
    trans = (axis_angle_to_matrix(yaw) @ (motion[..., SLICES["trans"]] + pelvis)[..., None])[..., 0] - pelvis
    out[..., SLICES["trans"]] = trans + torch.tensor([shift[0], 0.0, shift[1]], dtype=motion.dtype)
    return out


def test_shapes_match_the_registry():
    motion = random_motion()
    for name, feature_set in FEATURE_SETS.items():
        assert motion_features(motion, kind=name).shape == (2, feature_set.dim)
    with pytest.raises(ValueError, match="unknown motion feature set"):
        motion_features(motion, kind="face")


def test_body_features_ignore_where_the_body_faces_and_stands():
    motion = random_motion()
    moved = turned(motion, 2.0, (3.0, -1.5))
    assert torch.allclose(body_features(motion), body_features(moved), atol=1e-4)
    assert torch.allclose(hand_features(motion), hand_features(moved), atol=1e-5)


def test_hand_features_see_only_the_fingers_and_body_features_only_the_body():
    motion = random_motion()
    arms = motion.clone()
    arms[..., SLICES["pose_body"]] += 0.2
    assert torch.allclose(hand_features(motion), hand_features(arms), atol=1e-5)
    assert not torch.allclose(body_features(motion), body_features(arms), atol=1e-3)
    fingers = motion.clone()
    fingers[..., SLICES["pose_hand"]] += 0.2
    assert torch.allclose(body_features(motion), body_features(fingers), atol=1e-6)
    assert not torch.allclose(hand_features(motion), hand_features(fingers), atol=1e-3)


def test_body_shape_does_not_change_the_features():
    motion = random_motion()
    shaped = motion.clone()
    shaped[..., SLICES["betas"]] = 2.0
    assert torch.equal(body_features(motion), body_features(shaped))


def test_padding_is_masked_out():
    motion = random_motion(batch=1, frames=24)
    padded = torch.cat([motion, 5 * torch.randn(1, 10, FRAME_DIM, dtype=motion.dtype)], dim=1)
    mask = torch.arange(34)[None] < 24
    for kind in FEATURE_SETS:
        assert torch.allclose(motion_features(motion, kind=kind), motion_features(padded, mask, kind=kind), atol=1e-5)


def test_a_still_pose_has_zero_motion_statistics():
    motion = random_motion(batch=1)[:, :1].expand(1, 12, FRAME_DIM)
    feats = body_features(motion)
    pose, moving = 64, 25
    assert torch.allclose(feats[0, 2 * pose :], torch.zeros(2 * moving), atol=1e-6)  # speeds mean and std
    assert torch.allclose(feats[0, pose : 2 * pose], torch.zeros(pose), atol=1e-6)  # pose std


def test_too_short_sequences_are_errors():
    with pytest.raises(ValueError, match="F >= 2"):
        body_features(torch.zeros(1, 1, FRAME_DIM))
    mask = torch.tensor([[True, False, False]])
    with pytest.raises(ValueError, match="at least 2 valid frames"):
        hand_features(torch.zeros(1, 3, FRAME_DIM), mask)
