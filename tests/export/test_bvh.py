"""BVH export: read our files back with bvhio and compare rotations, offsets, timing and posed joints."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import torch

from motioncraft.errors import ConfigError, InputFileError, OutputExistsError
from motioncraft.export.bvh import (
    ROTATION_ORDERS,
    bvh_channels,
    read_bvh,
    smplx_bvh_skeleton,
    write_bvh,
)
from motioncraft.geometry.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from motioncraft.motion import layout
from motioncraft.motion.motion import Motion
from motioncraft.skeleton import JOINT_INDEX, JOINT_NAMES, PARENTS, joint_positions, rest_joints, sole_floor_height
from motioncraft.skeleton.fk import local_axis_angle

with warnings.catch_warnings():  # bvhio's "import glm" is flagged by PyGLM >= 2.8
    warnings.simplefilter("ignore", PendingDeprecationWarning)
    import bvhio

MAX_ANGLE_ERROR = 1e-4  # radians


def _angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angle of ``a^T b`` for rotation matrices ``(..., 3, 3)``."""
    cos = (np.einsum("...ij,...ij->...", a, b) - 1) / 2
    return np.arccos(np.clip(cos, -1.0, 1.0))


def _expected_local(motion: Motion, names: tuple[str, ...]) -> np.ndarray:
    rot = axis_angle_to_matrix(local_axis_angle(motion.data.double())).numpy()
    return rot[:, [JOINT_INDEX[n] for n in names]]


def test_round_trip_rotations_timing_and_hierarchy(tmp_path, motion):
    path = write_bvh(motion, tmp_path / "m.bvh")
    bvh = read_bvh(path)
    assert bvh.num_frames == motion.num_frames
    assert bvh.fps == pytest.approx(motion.fps, rel=1e-12)
    assert bvh.skeleton.num_joints == 55
    assert set(bvh.skeleton.names) == set(JOINT_NAMES)
    assert all(ch[-3:] == ("Zrotation", "Xrotation", "Yrotation") for ch in bvh.channels)
    assert bvh.channels[0][:3] == ("Xposition", "Yposition", "Zposition")
    # same tree as SMPL-X, by name
    for j, p in enumerate(bvh.skeleton.parents):
        name = bvh.skeleton.names[j]
        assert (p < 0) == (PARENTS[JOINT_INDEX[name]] < 0)
        if p >= 0:
            assert JOINT_INDEX[bvh.skeleton.names[p]] == PARENTS[JOINT_INDEX[name]]
    angles = _angle_between(_expected_local(motion, bvh.skeleton.names), bvh.rotations)
    assert angles.max() <= MAX_ANGLE_ERROR


def test_rest_offsets_follow_the_mean_betas_in_metres(tmp_path, motion):
    bvh = read_bvh(write_bvh(motion, tmp_path / "m.bvh"))
    rest = rest_joints(motion.betas.double().mean(0)).numpy()
    order = [JOINT_INDEX[n] for n in bvh.skeleton.names]
    # offsets are written to the micrometre, so the deepest finger tips drift by a few micrometres
    np.testing.assert_allclose(bvh.skeleton.rest_positions(), rest[order], atol=1e-5)
    # a neutral-shaped figure is about 1.6-1.7 m tall in joints + end sites
    assert 1.4 < smplx_bvh_skeleton().rest_height() < 1.8


def test_root_position_is_rest_pelvis_plus_trans(tmp_path, motion):
    bvh = read_bvh(write_bvh(motion, tmp_path / "m.bvh"))
    root = bvh.skeleton.names.index("pelvis")
    expected = rest_joints(motion.betas.double().mean(0))[0].numpy() + motion.trans.double().numpy()
    np.testing.assert_allclose(bvh.positions[:, root], expected, atol=2e-6)


def test_bvhio_world_positions_match_our_forward_kinematics(tmp_path, make_motion):
    """bvhio's own hierarchy FK on our file equals the SMPL-X joints: offsets, channels and order agree."""
    motion = make_motion(frames=4)
    path = write_bvh(motion, tmp_path / "m.bvh")
    root = bvhio.readAsHierarchy(str(path))
    expected = joint_positions(motion.data.double()).numpy()
    for frame in range(motion.num_frames):
        root.loadPose(frame)
        for joint, _, _ in root.layout():
            world = joint.PositionWorld
            np.testing.assert_allclose([world.x, world.y, world.z], expected[frame, JOINT_INDEX[joint.Name]], atol=1e-4)


def test_centimetres_scale_offsets_and_positions(tmp_path, motion):
    metres = read_bvh(write_bvh(motion, tmp_path / "m.bvh"))
    cm = read_bvh(write_bvh(motion, tmp_path / "cm.bvh", unit="cm"))
    np.testing.assert_allclose(cm.skeleton.offsets, 100 * metres.skeleton.offsets, atol=1e-4)
    np.testing.assert_allclose(cm.positions[:, 0], 100 * metres.positions[:, 0], atol=1e-3)
    assert _angle_between(cm.rotations, metres.rotations).max() <= MAX_ANGLE_ERROR


@pytest.mark.parametrize("order", ROTATION_ORDERS)
def test_every_rotation_order_round_trips(tmp_path, make_motion, order):
    motion = make_motion(frames=3, seed=3, angle=1.2)
    bvh = read_bvh(write_bvh(motion, tmp_path / f"{order}.bvh", rotation_order=order))
    assert bvh.channels[1] == tuple(f"{axis}rotation" for axis in order)
    assert _angle_between(_expected_local(motion, bvh.skeleton.names), bvh.rotations).max() <= MAX_ANGLE_ERROR


def test_gimbal_lock_is_exact(tmp_path):
    """ZXY's middle angle at +-90 degrees (e.g. a knee bent at a right angle) still round-trips."""
    data = torch.zeros(3, layout.FRAME_DIM)
    knee = layout.joint_dims(JOINT_INDEX["left_knee"])
    data[0, knee] = torch.tensor([math.pi / 2, 0.0, 0.0])
    data[1, knee] = torch.tensor([-math.pi / 2, 0.0, 0.0])
    r = axis_angle_to_matrix(torch.tensor([math.pi / 2 - 1e-7, 0.0, 0.0]))
    twist = axis_angle_to_matrix(torch.tensor([0.0, 0.0, 0.7]))
    data[2, knee] = matrix_to_axis_angle(twist @ r)
    motion = Motion(data)
    bvh = read_bvh(write_bvh(motion, tmp_path / "g.bvh"))
    assert _angle_between(_expected_local(motion, bvh.skeleton.names), bvh.rotations).max() <= MAX_ANGLE_ERROR


def test_euler_tracks_are_unwrapped(tmp_path):
    """A root spinning 20 degrees a frame gives a continuous yaw track, not jumps of 360 degrees."""
    frames = 40
    data = torch.zeros(frames, layout.FRAME_DIM)
    data[:, 1] = torch.remainder(torch.arange(frames) * math.radians(20) + math.pi, 2 * math.pi) - math.pi
    motion = Motion(data)
    skeleton = smplx_bvh_skeleton()
    values = bvh_channels(motion, skeleton)
    yaw = values[:, 5]  # root: 3 positions, then Z, X, Y
    assert np.abs(np.diff(yaw)).max() == pytest.approx(20.0, abs=1e-3)  # float32 motion data
    bvh = read_bvh(write_bvh(motion, tmp_path / "spin.bvh"))
    assert _angle_between(_expected_local(motion, bvh.skeleton.names), bvh.rotations).max() <= MAX_ANGLE_ERROR


def test_ground_puts_the_soles_on_zero(tmp_path, motion):
    bvh = read_bvh(write_bvh(motion, tmp_path / "g.bvh", ground=True))
    shift = sole_floor_height(motion.data.double())
    plain = read_bvh(write_bvh(motion, tmp_path / "p.bvh"))
    np.testing.assert_allclose(bvh.positions[:, 0, 1], plain.positions[:, 0, 1] - shift, atol=2e-6)
    assert shift != pytest.approx(0.0, abs=1e-3)


def test_refuses_to_overwrite_and_bad_options(tmp_path, motion):
    path = write_bvh(motion, tmp_path / "m.bvh")
    with pytest.raises(OutputExistsError, match="m.bvh"):
        write_bvh(motion, path)
    write_bvh(motion, path, overwrite=True)
    with pytest.raises(ConfigError, match="ZXY"):
        write_bvh(motion, tmp_path / "o.bvh", rotation_order="ZZY")
    with pytest.raises(ConfigError, match="cm"):
        write_bvh(motion, tmp_path / "u.bvh", unit="inch")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.bvh"]


def test_real_cmu_bvh_reads_through_the_same_path(shared_data):
    path = shared_data / "cmu" / "01_01.bvh"
    if not path.exists():
        pytest.skip(f"CMU sample {path} not found")
    bvh = read_bvh(path)
    header = path.read_text().split("MOTION", 1)[1].split()
    assert bvh.num_frames == int(header[1])
    assert bvh.fps == pytest.approx(120.0, rel=1e-3)
    assert bvh.skeleton.num_joints == 31
    assert bvh.skeleton.names[0] == "Hips"
    eye = np.einsum("...ji,...jk->...ik", bvh.rotations, bvh.rotations)
    np.testing.assert_allclose(eye, np.broadcast_to(np.eye(3), eye.shape), atol=1e-5)
    assert np.ptp(bvh.positions[:, 0], axis=0).max() > 1.0  # the subject jumps forward


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "HIERARCHY"),
        ("HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 3 Zrotation Xrotation Yrotation\n", "HIERARCHY section"),
        (
            "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Zrotation\n}\nMOTION\nFrames: 3\nFrame Time: 0.1\n1\n2\n",
            "3 frames",
        ),
        (
            "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Zrotation\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n1 2\n",
            "channels",
        ),
        (
            "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Zrotation\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\nx\n",
            "numeric",
        ),
        (
            "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Zrotation\n}\nMOTION\nFrames: 1\nFrame Time: 0\n1\n",
            "Frame Time",
        ),
    ],
)
def test_malformed_files_raise_instead_of_hanging(tmp_path, text, match):
    path = tmp_path / "bad.bvh"
    path.write_text(text)
    with pytest.raises(InputFileError, match=match) as info:
        read_bvh(path)
    assert "bad.bvh" in str(info.value)


def test_truncated_export_is_refused(tmp_path, motion):
    path = write_bvh(motion, tmp_path / "m.bvh")
    text = path.read_text()
    cut = tmp_path / "cut.bvh"
    cut.write_text(text[: len(text) - len(text.splitlines()[-1]) - 5])
    with pytest.raises(InputFileError, match="cut.bvh"):
        read_bvh(cut)
    with pytest.raises(InputFileError, match="does not exist"):
        read_bvh(tmp_path / "missing.bvh")
