from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from motioncraft.geometry.rotations import axis_angle_to_matrix
from motioncraft.motion.layout import FRAME_DIM, SLICES, joint_dims
from motioncraft.skeleton import contact, fk, rest_pose
from motioncraft.skeleton.kinematic_tree import JOINT_INDEX, PARENTS

D = torch.float64


def _motion(frames: int, gen: torch.Generator, *, scale: float = 0.4, betas: bool = True) -> torch.Tensor:
    m = torch.zeros(frames, FRAME_DIM, dtype=D)
    for name in ("root_orient", "pose_body", "pose_hand", "pose_jaw"):
        s = SLICES[name]
        m[:, s] = torch.randn(frames, s.stop - s.start, generator=gen, dtype=D) * scale
    m[:, SLICES["trans"]] = torch.randn(frames, 3, generator=gen, dtype=D)
    if betas:
        m[:, SLICES["betas"]] = torch.randn(10, generator=gen, dtype=D)  # one body for the whole clip
    return m


@pytest.fixture
def gen() -> torch.Generator:
    return torch.Generator().manual_seed(1)


def test_zero_pose_is_rest_pose_plus_trans(gen):
    m = torch.zeros(2, 5, FRAME_DIM, dtype=D)
    m[..., SLICES["trans"]] = torch.randn(2, 5, 3, generator=gen, dtype=D)
    m[..., SLICES["betas"]] = torch.randn(2, 1, 10, generator=gen, dtype=D)
    out = fk.motion_forward_kinematics(m)
    expected = rest_pose.rest_joints(m[..., SLICES["betas"]]) + m[..., None, SLICES["trans"]]
    assert out.positions.shape == (2, 5, 55, 3)
    torch.testing.assert_close(out.positions, expected)
    torch.testing.assert_close(out.rotations, torch.eye(3, dtype=D).expand(2, 5, 55, 3, 3))
    neutral = fk.joint_positions(m, betas_from_motion=False)
    torch.testing.assert_close(neutral, rest_pose.rest_joints(dtype=D) + m[..., None, SLICES["trans"]])


def test_root_rotation_turns_every_joint_about_the_pelvis(gen):
    m = torch.zeros(6, FRAME_DIM, dtype=D)
    m[:, SLICES["root_orient"]] = torch.randn(6, 3, generator=gen, dtype=D)
    m[:, SLICES["trans"]] = torch.randn(6, 3, generator=gen, dtype=D)
    rest = rest_pose.rest_joints(dtype=D)
    r = axis_angle_to_matrix(m[:, SLICES["root_orient"]])
    expected = ((rest - rest[0]) @ r.mT) + rest[0] + m[:, None, SLICES["trans"]]
    torch.testing.assert_close(fk.joint_positions(m), expected)
    # the pelvis itself stays at J0 + trans whatever the orientation (SMPL-X convention)
    torch.testing.assert_close(fk.joint_positions(m)[:, 0], rest[0] + m[:, SLICES["trans"]])


def test_matches_mannequin_forward_kinematics(gen):
    """Independent implementation (mannequin-x, numpy, float32) of the same SMPL-X skeleton."""
    mannequin = pytest.importorskip("mannequin")
    m = _motion(4, gen)
    m[:, SLICES["pose_jaw"]] = 0.0  # mannequin has no jaw
    betas = m[0, SLICES["betas"]].numpy().astype(np.float32)
    ours = list(range(22)) + list(range(25, 55))
    theirs = list(range(22)) + list(range(24, 54))  # skip their zero-length L_Hand/R_Hand
    for flat in (True, False):
        model = mannequin.Mannequin("convex", lod=2, shape=betas, flat_hand_mean=flat)
        f32 = m.numpy().astype(np.float32)
        transforms = model.forward_skeleton(
            f32[:, SLICES["pose_body"]].reshape(4, 21, 3),
            np.zeros((4, 3, 3), np.float32),
            f32[:, SLICES["pose_hand"]].reshape(4, 30, 3),
            pelvis_rotation=f32[:, SLICES["root_orient"]],
            global_translation=f32[:, SLICES["trans"]],
        )[:, theirs]
        out = fk.motion_forward_kinematics(m, flat_hand_mean=flat)
        np.testing.assert_allclose(out.positions[:, ours].numpy(), transforms[..., :3, 3], atol=2e-6)
        np.testing.assert_allclose(out.rotations[:, ours].numpy(), transforms[..., :3, :3], atol=2e-6)


def test_bone_lengths_are_preserved(gen):
    m = _motion(8, gen, scale=1.0)
    pos = fk.joint_positions(m)
    rest = rest_pose.rest_joints(m[:, SLICES["betas"]])
    parents = list(PARENTS[1:])
    torch.testing.assert_close(
        (pos[:, 1:] - pos[:, parents]).norm(dim=-1), (rest[:, 1:] - rest[:, parents]).norm(dim=-1)
    )


def test_jaw_moves_only_the_jaw_and_eyes_follow_the_head(gen):
    m = _motion(3, gen)
    base = fk.motion_forward_kinematics(m)
    m2 = m.clone()
    m2[:, SLICES["pose_jaw"]] += 0.5
    moved = fk.motion_forward_kinematics(m2)
    jaw = JOINT_INDEX["jaw"]
    others = [j for j in range(55) if j != jaw]
    torch.testing.assert_close(moved.positions, base.positions)  # jaw is a leaf: its position is fixed
    torch.testing.assert_close(moved.rotations[:, others], base.rotations[:, others])
    assert (moved.rotations[:, jaw] - base.rotations[:, jaw]).abs().max() > 0.1
    for eye in ("left_eye", "right_eye"):
        torch.testing.assert_close(base.rotations[:, JOINT_INDEX[eye]], base.rotations[:, JOINT_INDEX["head"]])


def test_local_axis_angle_reads_the_layout(gen):
    m = _motion(2, gen)
    aa = fk.local_axis_angle(m)
    for j in (0, 1, 21, 22, 25, 54):
        torch.testing.assert_close(aa[:, j], m[:, joint_dims(j)])
    assert aa[:, [23, 24]].abs().max() == 0
    relaxed = fk.local_axis_angle(m, flat_hand_mean=False)
    torch.testing.assert_close(relaxed[:, 25:], aa[:, 25:] + rest_pose.hand_mean(dtype=D))
    torch.testing.assert_close(relaxed[:, :25], aa[:, :25])
    with pytest.raises(ValueError, match="322"):
        fk.joint_positions(torch.zeros(3, 321))


def test_low_level_fk_on_a_custom_chain():
    # 0 -> 1 -> 2 along +x, 1 m bones; turning joint 1 by +90 deg about z sends joint 2 to (1, 1, 0)
    rest = torch.tensor([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]], dtype=D)
    local = torch.eye(3, dtype=D).repeat(3, 1, 1)
    local[1] = axis_angle_to_matrix(torch.tensor([0.0, 0.0, math.pi / 2], dtype=D))
    out = fk.forward_kinematics(local, rest, torch.tensor([0.0, 0.0, 5.0], dtype=D), parents=(-1, 0, 1))
    torch.testing.assert_close(out.positions, torch.tensor([[0.0, 0, 5], [1, 0, 5], [1, 1, 5]], dtype=D))
    with pytest.raises(ValueError, match="precede"):
        fk.forward_kinematics(local, rest, parents=(-1, 2, 0))
    with pytest.raises(ValueError, match="rest joints"):
        fk.forward_kinematics(local, rest[:2], parents=(-1, 0, 1))


def test_broadcasting_and_gradients(gen):
    m = _motion(3, gen).expand(2, 3, FRAME_DIM).contiguous()
    assert fk.joint_positions(m).shape == (2, 3, 55, 3)
    # shared rest pose, per-frame rotations
    rot = axis_angle_to_matrix(fk.local_axis_angle(m))
    out = fk.forward_kinematics(rot, rest_pose.rest_joints(dtype=D))
    assert out.positions.shape == (2, 3, 55, 3)
    # gradients through root, a body joint, a finger, trans and betas (a few inputs keep gradcheck fast)
    base = _motion(1, gen)
    dims = sorted(set(range(*joint_dims(JOINT_INDEX["left_elbow"]).indices(FRAME_DIM))) | {0, 1, 2, 70, 310, 312, 315})
    params = base[0, dims].clone().requires_grad_()

    def positions(p: torch.Tensor) -> torch.Tensor:
        m = base.clone()
        m[0, dims] = p
        return fk.joint_positions(m)

    assert torch.autograd.gradcheck(positions, (params,))


def test_float32_input_gives_float32_output(gen):
    m = _motion(2, gen).float()
    out = fk.motion_forward_kinematics(m)
    assert out.positions.dtype == torch.float32 and out.rotations.dtype == torch.float32


def test_beat2_clip_is_an_upright_person_standing_on_the_floor(shared_data):
    """Real BEAT2 SMPL-X clip (Y up). Standing height = head joint above the foot-joint floor plus the
    rest-pose crown-above-head and sole-below-toe distances for the clip's betas."""
    path = shared_data / "beat2" / "smplxflame_30" / "2_scott_0_1_1.npz"
    if not path.is_file():
        pytest.skip(f"BEAT2 sample not found at {path}")
    with np.load(path, allow_pickle=False) as data:
        poses = torch.from_numpy(data["poses"]).to(D)
        trans = torch.from_numpy(data["trans"]).to(D)
        betas = torch.from_numpy(data["betas"][:10]).to(D)
    m = torch.zeros(len(poses), FRAME_DIM, dtype=D)
    m[:, SLICES["root_orient"]] = poses[:, :3]
    m[:, SLICES["pose_body"]] = poses[:, 3:66]
    m[:, SLICES["pose_jaw"]] = poses[:, 66:69]
    m[:, SLICES["pose_hand"]] = poses[:, 75:165]
    m[:, SLICES["trans"]] = trans
    m[:, SLICES["betas"]] = betas
    joints = fk.joint_positions(m)

    head, pelvis = JOINT_INDEX["head"], JOINT_INDEX["pelvis"]
    assert (joints[:, head, 1] > joints[:, pelvis, 1] + 0.3).all()

    floor = contact.floor_height(joints)
    lowest_foot = contact.foot_heights(joints, floor).amin(-1)
    assert (lowest_foot.abs() < 0.05).double().mean() > 0.95
    assert lowest_foot.median() < 0.03

    rest = rest_pose.rest_joints(betas)
    stature = rest_pose.rest_stature(betas)
    crown_above_head = stature.head_top - rest[head, 1]
    toe_above_sole = rest[[JOINT_INDEX["left_foot"], JOINT_INDEX["right_foot"]], 1].min() - stature.sole
    height = (joints[:, head, 1] - floor).median() + crown_above_head + toe_above_sole
    assert 1.5 < height < 1.9
    # the speaker stands still: toes are in contact most of the time
    assert contact.foot_contacts(joints)[:, [1, 3]].double().mean() > 0.6


# --- rest pose (skeleton/rest_pose.py) ---


def test_rest_pose_is_the_smplx_neutral_skeleton_in_the_smplx_frame():
    rest = rest_pose.rest_joints(dtype=D)
    assert rest.shape == (55, 3) and rest.dtype == D
    # SMPL-X neutral pelvis sits below the origin: datasets' trans values assume exactly this
    torch.testing.assert_close(rest[0], torch.tensor([0.0031, -0.3514, 0.0120], dtype=D), atol=1e-4, rtol=0)
    y = {name: rest[JOINT_INDEX[name], 1] for name in ("head", "neck", "pelvis", "left_knee", "left_ankle")}
    assert y["head"] > y["neck"] > y["pelvis"] > y["left_knee"] > y["left_ankle"]  # Y up
    assert rest[JOINT_INDEX["left_wrist"], 0] > 0.5 > -0.5 > rest[JOINT_INDEX["right_wrist"], 0]  # left = +x
    assert rest[JOINT_INDEX["left_foot"], 2] > rest[JOINT_INDEX["left_ankle"], 2]  # toes point +z (forward)
    # the zero-length mannequin hand joints were dropped: fingers hang off the wrists
    assert (rest[25] - rest[JOINT_INDEX["left_wrist"]]).norm() > 0.05


def test_derived_face_joints_sit_in_the_head():
    rest = rest_pose.rest_joints(dtype=D)
    head = rest[JOINT_INDEX["head"]]
    stature = rest_pose.rest_stature(dtype=D)
    left, right, jaw = (rest[JOINT_INDEX[n]] for n in ("left_eye", "right_eye", "jaw"))
    torch.testing.assert_close(left * torch.tensor([-1.0, 1, 1], dtype=D), right, atol=1e-5, rtol=0)  # mirrored
    assert 0.025 < left[0] < 0.04  # half an interpupillary distance
    assert head[1] < left[1] < stature.head_top - 0.08 and left[2] > head[2] + 0.05
    assert jaw[2] > head[2] and abs(jaw[1] - head[1]) < 0.03


def test_betas_act_linearly_and_only_the_first_ten_count(gen):
    b1, b2 = torch.randn(2, 10, generator=gen, dtype=D)
    r0 = rest_pose.rest_joints(dtype=D)
    delta = lambda b: rest_pose.rest_joints(b) - r0  # noqa: E731
    torch.testing.assert_close(delta(b1 + b2), delta(b1) + delta(b2))
    assert delta(b1).abs().max() > 0.01
    extra = torch.cat([b1, torch.randn(290, generator=gen, dtype=D)])
    torch.testing.assert_close(rest_pose.rest_joints(extra), rest_pose.rest_joints(b1))
    torch.testing.assert_close(
        rest_pose.rest_joints(b1[:3]), rest_pose.rest_joints(torch.cat([b1[:3], torch.zeros(7, dtype=D)]))
    )
    assert rest_pose.rest_joints(torch.zeros(4, 2, 10)).shape == (4, 2, 55, 3)
    assert rest_pose.rest_joints(b1.float()).dtype == torch.float32


def test_hand_mean_and_stature():
    hm = rest_pose.hand_mean(dtype=D)
    assert hm.shape == (30, 3)
    # SMPL-X's right hand mean mirrors the left one (x kept, y and z negated)
    torch.testing.assert_close(hm[15:], hm[:15] * torch.tensor([1.0, -1, -1], dtype=D))
    assert hm.abs().max() > 0.3
    neutral = rest_pose.rest_stature(dtype=D)
    assert 1.6 < neutral.height < 1.85
    assert neutral.sole < rest_pose.rest_joints(dtype=D)[:, 1].min()
    shaped = rest_pose.rest_stature(torch.tensor([[2.0] + [0.0] * 9, [-2.0] + [0.0] * 9], dtype=D))
    assert shaped.height.shape == (2,) and (shaped.height[0] - shaped.height[1]).abs() > 0.05
