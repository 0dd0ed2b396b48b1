"""Values a motion marks absent (``present`` False) are written as the neutral value in every export format."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from motioncraft.export import EXPORT_FORMATS, export_motion
from motioncraft.motion import layout
from motioncraft.motion.motion import Motion

ABSENT = ("pose_jaw", "face_expr", "face_shape", "pose_hand")


@pytest.fixture
def noisy_absent(make_motion) -> Motion:
    """A motion whose absent slots hold noise (what a sampler left there on 7fcffa7)."""
    motion = make_motion(frames=10)
    present = torch.ones(layout.FRAME_DIM, dtype=torch.bool)
    data = motion.data.clone()
    g = torch.Generator().manual_seed(1)
    for name in ABSENT:
        present[layout.SLICES[name]] = False
        data[:, layout.SLICES[name]] = torch.randn(
            data.shape[0], layout.SLICES[name].stop - layout.SLICES[name].start, generator=g
        )
    return Motion(data, motion.fps, present, dict(motion.meta))


def test_every_format_is_covered():
    assert set(EXPORT_FORMATS) == {"mc", "amass", "beat2", "bvh", "glb", "gltf"}


@pytest.mark.parametrize("fmt", ["mc", "amass", "beat2"])
def test_npz_files_hold_zeros_where_the_motion_has_no_data(tmp_path, noisy_absent, fmt):
    path = export_motion(noisy_absent, tmp_path / f"{fmt}.npz", fmt)
    present = noisy_absent.present.numpy()
    with np.load(path) as z:
        mask = z["present" if fmt == "mc" else "motioncraft_present"]
        assert np.array_equal(mask, present)
        if fmt == "mc":
            assert np.array_equal(z["motion"][:, ~present], np.zeros((10, int((~present).sum())), np.float32))
            assert np.array_equal(z["motion"][:, present], noisy_absent.data[:, present].numpy())
        else:
            assert not z["poses"][:, 66:69].any() and not z["poses"][:, 75:].any()  # jaw, fingers
            assert z["poses"][:, 3:66].any()
        if fmt == "beat2":
            assert not z["expressions"].any()
    back = Motion.load(path)
    assert not back.data[:, ~back.present].any()


def test_bvh_has_neutral_jaw_and_fingers(tmp_path, noisy_absent):
    pytest.importorskip("bvhio")
    from motioncraft.export import read_bvh

    bvh = read_bvh(export_motion(noisy_absent, tmp_path / "m.bvh"))
    names = bvh.skeleton.names
    neutral = [names.index(n) for n in names if n == "jaw" or "index" in n or "thumb" in n or "pinky" in n]
    identity = np.broadcast_to(np.eye(3), (bvh.num_frames, len(neutral), 3, 3))
    assert np.array_equal(bvh.rotations[:, neutral], identity)
    assert not np.allclose(bvh.rotations[:, names.index("left_elbow")], np.eye(3))


@pytest.mark.parametrize("fmt", ["glb", "gltf"])
def test_gltf_has_neutral_jaw_and_fingers(tmp_path, noisy_absent, fmt):
    pytest.importorskip("pygltflib")
    from motioncraft.export import read_gltf

    gltf = read_gltf(export_motion(noisy_absent, tmp_path / f"m.{fmt}"))
    names = gltf.names
    neutral = [names.index(n) for n in names if n == "jaw" or "index" in n or "thumb" in n or "pinky" in n]
    identity = np.broadcast_to([0.0, 0.0, 0.0, 1.0], (gltf.num_frames, len(neutral), 4))
    # quaternions written as float32: the identity is exact, a noisy joint is ~0.1 away
    np.testing.assert_array_equal(np.abs(gltf.rotations[:, neutral]), identity)
    assert not np.allclose(gltf.rotations[:, names.index("left_elbow")], [0.0, 0.0, 0.0, 1.0])


def test_the_motion_in_memory_is_left_as_it_is(tmp_path, noisy_absent):
    before = noisy_absent.data.clone()
    export_motion(noisy_absent, tmp_path / "m.npz", "mc")
    assert torch.equal(noisy_absent.data, before)
