"""SMPL-H joint rotations into the MC-Bench SMPL-X layout (FineDance's 52-joint motions).

SMPL-H has 52 joints: the 22 body joints of SMPL-X (pelvis 0 .. right_wrist 21, same order and names) and
30 finger joints (left hand 22..36, right hand 37..51, each index1-3, middle1-3, pinky1-3, ring1-3,
thumb1-3, the order SMPL-X uses for its joints 25..54). SMPL-X adds jaw (22) and eyes (23, 24) between
them, so the mapping is direct: body ``j -> j`` and hands ``j -> j + 3``. Jaw, face and betas are not in
SMPL-H data: they hold the neutral 0 and are marked absent. SMPL-H finger rotations are read as absolute
(``flat_hand_mean=True``), the MC-Bench convention.
"""

from __future__ import annotations

import torch
from torch import Tensor

from motioncraft.motion.layout import FRAME_DIM, SLICES, joint_dims

SMPLH_NUM_JOINTS = 52
#: ``SMPLH_TO_SMPLX[i]`` is the SMPL-X joint that SMPL-H joint ``i`` drives.
SMPLH_TO_SMPLX: tuple[int, ...] = tuple(range(22)) + tuple(range(25, 55))
#: MC-Bench slots an SMPL-H motion fills (everything else is absent).
SMPLH_SLOTS: tuple[str, ...] = ("root_orient", "pose_body", "pose_hand", "trans")

_DIMS: tuple[int, ...] = tuple(d for j in SMPLH_TO_SMPLX for d in range(joint_dims(j).start, joint_dims(j).stop))


def smplh_present() -> Tensor:
    """``(322,)`` bool: the values an SMPL-H motion provides."""
    present = torch.zeros(FRAME_DIM, dtype=torch.bool)
    for slot in SMPLH_SLOTS:
        present[SLICES[slot]] = True
    return present


def smplh_to_mcbench(rotations: Tensor, trans: Tensor) -> tuple[Tensor, Tensor]:
    """``(F, 52, 3)`` axis-angle SMPL-H rotations and ``(F, 3)`` translation -> ``(F, 322)`` motion, present mask."""
    if rotations.ndim != 3 or rotations.shape[1:] != (SMPLH_NUM_JOINTS, 3):
        raise ValueError(f"expected SMPL-H rotations (F, {SMPLH_NUM_JOINTS}, 3), got {tuple(rotations.shape)}")
    if trans.shape != (rotations.shape[0], 3):
        raise ValueError(f"expected translation ({rotations.shape[0]}, 3), got {tuple(trans.shape)}")
    data = rotations.new_zeros(rotations.shape[0], FRAME_DIM)
    data[:, list(_DIMS)] = rotations.flatten(1)
    data[:, SLICES["trans"]] = trans.to(data.dtype)
    return data, smplh_present()
