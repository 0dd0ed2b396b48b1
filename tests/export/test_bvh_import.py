"""Reading SMPL-X BVH files back into motions: our exporter's files round-trip, other skeletons are refused.

Tolerances: the BVH text keeps 6 decimals of degrees (1.7e-8 rad) and of the length unit, and the motion is
float32; rotations come back within 1e-5 rad and translations within 1e-5 m. Betas are fitted to offsets
rounded to 1e-6 units, which the 10 shape directions amplify to a few 1e-4 in metres (1e-5 in centimetres).
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from motioncraft.export.bvh import write_bvh
from motioncraft.export.bvh_import import SmplxSkeletonError, load_bvh_motion
from motioncraft.geometry.rotations import axis_angle_to_matrix


def _max_angle(a: torch.Tensor, b: torch.Tensor) -> float:
    ra, rb = axis_angle_to_matrix(a.double().reshape(-1, 3)), axis_angle_to_matrix(b.double().reshape(-1, 3))
    cos = ((ra.transpose(-1, -2) @ rb).diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2
    return float(torch.arccos(cos.clamp(-1, 1)).max())


@pytest.mark.parametrize("unit, betas_tol", [("m", 1e-3), ("cm", 1e-4)])
def test_exported_bvh_reads_back_as_the_same_motion(tmp_path, make_motion, unit, betas_tol):
    motion = make_motion(frames=16, fps=24.0, angle=0.6)
    back = load_bvh_motion(write_bvh(motion, tmp_path / "m.bvh", unit=unit, rotation_order="XYZ"))
    assert back.fps == pytest.approx(24.0) and back.num_frames == 16 and back.meta["unit"] == unit
    for slot in ("root_orient", "pose_body", "pose_hand", "pose_jaw"):
        assert _max_angle(back.slot(slot), motion.slot(slot)) < 1e-5, slot
    assert (back.trans - motion.trans).abs().max() < 1e-5
    assert (back.betas - motion.betas).abs().max() < betas_tol
    assert not back.is_present("face_expr") and back.is_present("pose_hand") and back.is_present("betas")


def test_real_cmu_bvh_is_refused_as_another_skeleton(shared_data):
    path = shared_data / "cmu" / "01_01.bvh"
    if not path.is_file():
        pytest.skip("real CMU BVH not available")
    with pytest.raises(SmplxSkeletonError, match=r"another skeleton \(31 joints: Hips, .*not SMPL-X"):
        load_bvh_motion(path)


def test_smplx_names_on_another_body_or_hierarchy_are_refused(tmp_path, motion):
    text = write_bvh(motion, tmp_path / "m.bvh").read_text()
    head, _, tail = text.partition("MOTION")
    stretched = []
    for line in head.splitlines():  # every bone 1.5x longer: no SMPL-X body has these offsets
        if line.strip().startswith("OFFSET"):
            values = np.array(line.split()[1:], dtype=float) * 1.5
            line = line[: line.index("OFFSET")] + "OFFSET " + " ".join(f"{v:.6f}" for v in values)
        stretched.append(line)
    (tmp_path / "big.bvh").write_text("\n".join(stretched) + "\nMOTION" + tail)
    with pytest.raises(SmplxSkeletonError, match="not those of an SMPL-X body"):
        load_bvh_motion(tmp_path / "big.bvh")
    (tmp_path / "renamed.bvh").write_text(text.replace("JOINT left_knee", "JOINT LeftLeg"))
    with pytest.raises(SmplxSkeletonError, match="another skeleton"):
        load_bvh_motion(tmp_path / "renamed.bvh")
