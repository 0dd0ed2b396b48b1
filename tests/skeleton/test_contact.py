from __future__ import annotations

import pytest
import torch

from motioncraft.skeleton import contact, rest_pose
from motioncraft.skeleton.kinematic_tree import JOINT_INDEX

D = torch.float64
FPS = 30.0
LEFT = [JOINT_INDEX["left_ankle"], JOINT_INDEX["left_foot"]]


def _standing(frames: int = 60, lift: float = 0.0) -> torch.Tensor:
    """Rest-pose body standing still with its lowest toe joint at height ``lift``."""
    rest = rest_pose.rest_joints(dtype=D)
    toe = rest[[JOINT_INDEX["left_foot"], JOINT_INDEX["right_foot"]], 1].min()
    joints = rest.expand(frames, 55, 3).clone()
    joints[..., 1] += lift - toe
    return joints


def test_floor_of_a_standing_body_is_its_toe_level():
    joints = _standing(lift=0.3)
    torch.testing.assert_close(contact.floor_height(joints), torch.tensor(0.3, dtype=D))
    heights = contact.foot_heights(joints)
    assert heights.shape == (60, 4)
    assert heights[:, [1, 3]].min() == 0.0 and heights[:, [1, 3]].max() < 0.005
    assert (heights[:, [0, 2]] > 0.04).all()  # ankles stand above the toes
    assert contact.CONTACT_NAMES == ("left_ankle", "left_foot", "right_ankle", "right_foot")


def test_floor_ignores_a_few_outlier_frames():
    joints = _standing(frames=100)
    joints[7, LEFT, 1] -= 0.5  # one glitch frame through the floor
    assert abs(contact.floor_height(joints)) < 1e-6
    assert contact.floor_height(joints, quantile=0.0) < -0.4


def test_ground_puts_the_floor_at_the_requested_height():
    joints = torch.stack([_standing(lift=0.7), _standing(lift=-0.2)])  # two sequences
    grounded = contact.ground(joints)
    torch.testing.assert_close(contact.floor_height(grounded), torch.zeros(2, dtype=D))
    torch.testing.assert_close(grounded[..., [0, 2]], joints[..., [0, 2]])  # only the up axis moves
    lifted = contact.ground(joints, height=0.02)
    torch.testing.assert_close(contact.floor_height(lifted), torch.full((2,), 0.02, dtype=D))


def test_z_up_data():
    joints = _standing(lift=0.4)
    z_up = joints[..., [0, 2, 1]]
    torch.testing.assert_close(contact.floor_height(z_up, up_axis=2), torch.tensor(0.4, dtype=D))
    grounded = contact.ground(z_up, up_axis=2)
    torch.testing.assert_close(contact.floor_height(grounded, up_axis=2), torch.tensor(0.0, dtype=D))


def test_contacts_follow_height_and_speed():
    joints = _standing(frames=60)
    joints[20:40, LEFT, 1] += 0.3  # left foot raised for frames 20..39
    c = contact.foot_contacts(joints, fps=FPS)
    assert c.dtype == torch.bool and c.shape == (60, 4)
    assert not c[22:38, :2].any()
    assert c[:18, :2].all() and c[42:, :2].all()
    assert c[:, 2:].all()  # right foot planted throughout


def test_sliding_foot_is_not_in_contact_unless_speed_is_ignored():
    joints = _standing(frames=30)
    joints[:, LEFT, 0] += torch.linspace(0, 1, 30, dtype=D)[:, None]  # 1 m in 29 frames: ~1 m/s
    torch.testing.assert_close(contact.foot_speeds(joints, FPS)[:, 0], torch.full((30,), FPS / 29, dtype=D))
    assert not contact.foot_contacts(joints, FPS)[:, :2].any()
    assert contact.foot_contacts(joints, FPS, velocity_thresh=None)[:, :2].all()
    assert contact.foot_contacts(joints, FPS, velocity_thresh=2.0)[:, :2].all()


def test_height_threshold_per_joint_or_scalar():
    joints = _standing(frames=10)
    assert not contact.foot_contacts(joints, height_thresh=0.03)[:, [0, 2]].any()  # ankles are ~6 cm up
    assert contact.foot_contacts(joints, height_thresh=(0.1, 0.03, 0.1, 0.03)).all()
    with pytest.raises(ValueError, match="height_thresh"):
        contact.foot_contacts(joints, height_thresh=(0.1, 0.1))


def test_shapes_are_checked_and_short_clips_work():
    with pytest.raises(ValueError, match="55, 3"):
        contact.floor_height(torch.zeros(10, 24, 3))
    with pytest.raises(ValueError, match="up_axis"):
        contact.floor_height(_standing(frames=3), up_axis=3)
    one = _standing(frames=1)
    assert contact.foot_speeds(one).shape == (1, 4)
    assert contact.foot_contacts(one).all()
