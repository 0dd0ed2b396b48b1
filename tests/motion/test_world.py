"""Turning a motion's world between AMASS's Z-up and MotionCraft's Y-up: rigid, invertible, upright."""

from __future__ import annotations

import math

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from motioncraft.motion import layout
from motioncraft.motion.motion import Motion
from motioncraft.motion.world import Y_UP_TO_Z_UP, Z_UP_TO_Y_UP, rotate_world, y_up_to_z_up, z_up_to_y_up
from motioncraft.skeleton.fk import joint_positions
from motioncraft.testing.numerics import assert_close_ulps

HEAD, LEFT_FOOT, RIGHT_FOOT = 15, 10, 11


def _moving(frames: int = 8, seed: int = 3) -> Motion:
    gen = torch.Generator().manual_seed(seed)
    data = 0.3 * torch.randn(frames, layout.FRAME_DIM, generator=gen)
    data[:, layout.SLICES["betas"]] = torch.randn(layout.NUM_BETAS, generator=gen)  # one body shape
    return Motion(data)


def test_the_two_turns_are_the_quarter_turns_about_x() -> None:
    # checked against scipy, not against our own rotation code
    np.testing.assert_allclose(Z_UP_TO_Y_UP, Rotation.from_rotvec([-math.pi / 2, 0, 0]).as_matrix(), atol=1e-15)
    np.testing.assert_allclose(Y_UP_TO_Z_UP, Rotation.from_rotvec([math.pi / 2, 0, 0]).as_matrix(), atol=1e-15)
    assert np.array_equal(np.array(Z_UP_TO_Y_UP) @ np.array(Y_UP_TO_Z_UP), np.eye(3))
    assert np.array_equal(np.array(Y_UP_TO_Z_UP) @ [0, 1, 0], [0, 0, 1])  # our up becomes AMASS's up


def test_root_rotations_are_composed_as_scipy_composes_them() -> None:
    gen = torch.Generator().manual_seed(0)
    root = 2.0 * torch.randn(500, 3, generator=gen, dtype=torch.float64)
    root[:10] *= (math.pi - 1e-9) / root[:10].norm(dim=-1, keepdim=True)  # near the half turn
    root[10:20] *= 1e-9  # near the identity
    root[20] = 0.0
    data = torch.zeros(len(root), 1, layout.FRAME_DIM, dtype=torch.float64)
    data[:, 0, layout.SLICES["root_orient"]] = root
    turned = rotate_world(data, Y_UP_TO_Z_UP)[:, 0, layout.SLICES["root_orient"]]
    expected = (Rotation.from_matrix(np.array(Y_UP_TO_Z_UP)) * Rotation.from_rotvec(root.numpy())).as_rotvec()
    np.testing.assert_allclose(turned.numpy(), expected, rtol=0, atol=1e-12)


def test_rotate_world_turns_every_joint_rigidly() -> None:
    motion = _moving()
    before = joint_positions(motion.data.double())
    after = joint_positions(rotate_world(motion.data.double(), Y_UP_TO_Z_UP))
    expected = before @ torch.tensor(Y_UP_TO_Z_UP, dtype=torch.float64).T
    # float64 all the way; FK chains ~20 rotations of values up to ~1.5 m: 2**12 float64 ULPs at 2 m is 2e-12 m
    assert_close_ulps(after, expected, ulps=2**12, scale=2.0)
    unchanged = [s for s in layout.SLICES if s not in ("root_orient", "trans")]
    turned = rotate_world(motion.data, Y_UP_TO_Z_UP)
    for slot in unchanged:
        assert torch.equal(turned[:, layout.SLICES[slot]], motion.data[:, layout.SLICES[slot]]), slot


def test_z_up_and_y_up_are_inverse() -> None:
    motion = _moving()
    back = z_up_to_y_up(y_up_to_z_up(motion))
    # two float64 turns between float32 roundings: at most 1 float32 ULP of the slot's magnitude apart
    assert_close_ulps(back.data, motion.data, ulps=2, scale=motion.data.abs().amax(dim=0).clamp(min=1.0))
    assert torch.equal(back.present, motion.present) and back.fps == motion.fps


def test_a_hand_built_z_up_standing_figure_stands_upright_in_y_up() -> None:
    data = torch.zeros(1, layout.FRAME_DIM)
    data[0, layout.SLICES["root_orient"]] = torch.tensor([math.pi / 2, 0.0, 0.0])  # AMASS: standing, Z up
    data[0, layout.SLICES["trans"]] = torch.tensor([0.4, -0.2, 0.95])
    ours = z_up_to_y_up(Motion(data))
    torch.testing.assert_close(ours.root_orient, torch.zeros(1, 3), atol=1e-6, rtol=0)  # float32 of ~1e-16
    joints = joint_positions(ours.data.double())[0]
    feet = joints[[LEFT_FOOT, RIGHT_FOOT]].mean(dim=0)
    assert joints[HEAD, 1] - feet[1] > 1.3  # a standing adult: head ~1.55 m above the feet, along +Y
    assert torch.linalg.vector_norm(joints[HEAD, [0, 2]] - feet[[0, 2]]) < 0.1
    # the pelvis is where the Z-up file put it, turned: (x, y, z) -> (x, z, -y)
    pelvis_z_up = torch.tensor([0.4, -0.2, 0.95], dtype=torch.float64) + _rest_pelvis()
    torch.testing.assert_close(
        joints[0], pelvis_z_up[[0, 2, 1]] * torch.tensor([1.0, 1.0, -1.0], dtype=torch.float64), atol=1e-6, rtol=0
    )


def _rest_pelvis() -> torch.Tensor:
    from motioncraft.skeleton.rest_pose import rest_joints

    return rest_joints(dtype=torch.float64)[0]
