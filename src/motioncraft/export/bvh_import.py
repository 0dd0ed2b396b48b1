"""Read a BVH file of the 55-joint SMPL-X skeleton (as :func:`~motioncraft.export.bvh.write_bvh` writes it)
back into a :class:`~motioncraft.motion.Motion`.

What the file must be: joints named as SMPL-X's (``pelvis`` ... ``right_thumb3``; the eyes may be left
out) in SMPL-X's hierarchy, rest offsets of an SMPL-X body in metres or centimetres, the root with position
channels. Any rotation-channel order works (bvhio composes them). A BVH of another skeleton (CMU, Mixamo,
SMPL-H, ...) is refused with a message that says so: its joints do not map onto SMPL-X without retargeting.

How the values come back:

* **Rotations**: each joint's local rotation is its SMPL-X local rotation (the BVH rest pose is SMPL-X's
  zero pose), converted to axis-angle into the root, body, jaw and finger slots; eyes are dropped.
* **Unit and body shape**: ``rest_joints`` is linear in the 10 betas, so the file's 55 offsets determine
  the betas by least squares, once for metres and once for centimetres; the unit that fits is taken. A
  fit worse than :data:`OFFSET_TOLERANCE_M` means the skeleton is not an SMPL-X body and is refused.
* **Translation**: the root's position channels are ``rest pelvis + trans`` (the exporter's convention),
  so ``trans = position - root offset``; the axes are the file's own (MotionCraft writes Y up).
* **Frame rate**: ``1 / Frame Time``; nothing is resampled here.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import torch

from motioncraft.errors import InputFileError
from motioncraft.export.bvh import BVH_UNITS, BvhMotion, read_bvh
from motioncraft.geometry.rotations import matrix_to_axis_angle
from motioncraft.motion import layout
from motioncraft.motion.motion import Motion
from motioncraft.skeleton.kinematic_tree import JOINT_INDEX, JOINT_NAMES, PARENTS, UNSTORED_JOINTS
from motioncraft.skeleton.rest_pose import NUM_SHAPE_BETAS, rest_joints

__all__ = ["OFFSET_TOLERANCE_M", "SmplxSkeletonError", "load_bvh_motion"]

#: Largest difference (metres) between a file's bone offsets and the best-fitting SMPL-X body's.
OFFSET_TOLERANCE_M = 0.005
_OPTIONAL = frozenset(JOINT_NAMES[j] for j in UNSTORED_JOINTS)
_PRESENT_SLOTS = ("root_orient", "pose_body", "pose_hand", "pose_jaw", "trans", "betas")


class SmplxSkeletonError(InputFileError):
    """A BVH file whose skeleton is not the SMPL-X one."""


def load_bvh_motion(path: str | Path) -> Motion:
    """The motion of an SMPL-X BVH file at the file's frame rate (see the module docstring)."""
    path = Path(path)
    _refuse_other_skeletons(path)
    bvh = read_bvh(path)
    index = _smplx_index(bvh, path)
    unit, scale, betas = _fit_body(bvh, index, path)
    frames = bvh.num_frames
    data = torch.zeros(frames, layout.FRAME_DIM, dtype=torch.float64)
    rotations = torch.from_numpy(np.ascontiguousarray(bvh.rotations, dtype=np.float64))
    for file_j, smplx_j in enumerate(index):
        if smplx_j in UNSTORED_JOINTS:
            continue
        data[:, layout.joint_dims(smplx_j)] = matrix_to_axis_angle(rotations[:, file_j])
    root = index.index(0)
    trans = (bvh.positions[:, root] - bvh.skeleton.offsets[root]) / scale
    data[:, layout.SLICES["trans"]] = torch.from_numpy(trans)
    data[:, layout.SLICES["betas"]] = torch.from_numpy(betas)
    present = torch.zeros(layout.FRAME_DIM, dtype=torch.bool)
    for slot in _PRESENT_SLOTS:
        present[layout.SLICES[slot]] = True
    try:
        return Motion(data.to(torch.float32), bvh.fps, present, {"source": "bvh", "unit": unit})
    except ValueError as exc:
        raise InputFileError(str(exc), path=path) from None


_JOINT_LINE = re.compile(r"^\s*(?:ROOT|JOINT)\s+(\S+)", re.IGNORECASE)


def _refuse_other_skeletons(path: Path) -> None:
    """Refuse a file whose HIERARCHY names other joints before its (possibly long) motion is parsed."""
    names = []
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            for line in fh:
                if line.strip().upper().startswith("MOTION"):
                    break
                match = _JOINT_LINE.match(line)
                if match:
                    names.append(match.group(1))
    except OSError:
        return  # read_bvh reports unreadable files
    if names:
        _check_names(tuple(names), path)


def _check_names(names: tuple[str, ...], path: Path) -> None:
    unknown = [n for n in names if n not in JOINT_INDEX]
    missing = [n for n in JOINT_NAMES if n not in names and n not in _OPTIONAL]
    if unknown or missing:
        shown = ", ".join(names[:6]) + (", ..." if len(names) > 6 else "")
        raise SmplxSkeletonError(
            f"is a BVH of another skeleton ({len(names)} joints: {shown}), not SMPL-X; only BVH files of the "
            "55-joint SMPL-X skeleton (joints pelvis ... right_thumb3, as 'motioncraft export' writes them) can be "
            "read: retarget the motion to SMPL-X first",
            path=path,
        )


def _smplx_index(bvh: BvhMotion, path: Path) -> list[int]:
    """SMPL-X joint index of each of the file's joints; :class:`SmplxSkeletonError` when it is another skeleton."""
    names = bvh.skeleton.names
    _check_names(names, path)
    index = [JOINT_INDEX[n] for n in names]
    for file_j, file_p in enumerate(bvh.skeleton.parents):
        want = PARENTS[index[file_j]]
        got = -1 if file_p < 0 else index[file_p]
        if got != want:
            expected = "none (the root)" if want < 0 else JOINT_NAMES[want]
            raise SmplxSkeletonError(
                f"has SMPL-X joint names but not its hierarchy: the parent of {names[file_j]!r} is "
                f"{names[file_p] if file_p >= 0 else 'none'!r}, SMPL-X's is {expected}",
                path=path,
            )
    if "Xposition" not in bvh.channels[index.index(0)]:
        raise InputFileError("has no position channels on the root joint 'pelvis'; the root path is unknown", path=path)
    return index


def _fit_body(bvh: BvhMotion, index: list[int], path: Path) -> tuple[str, float, np.ndarray]:
    """``(unit, metres-to-unit factor, betas (10,))`` whose SMPL-X rest offsets best match the file's."""
    joints = np.asarray(index)
    parents = np.asarray([PARENTS[j] for j in index])
    base = rest_joints(dtype=torch.float64).numpy()
    eye = torch.eye(NUM_SHAPE_BETAS, dtype=torch.float64)
    dirs = (rest_joints(eye).numpy() - base).transpose(1, 2, 0)  # (55, 3, 10): d rest / d beta

    def offsets(table: np.ndarray) -> np.ndarray:
        return table[joints] - np.where(parents[:, None, None] >= 0, table[np.maximum(parents, 0)], 0.0)

    a = offsets(dirs).reshape(-1, NUM_SHAPE_BETAS)
    c = offsets(base[..., None])[..., 0].reshape(-1)
    best: tuple[float, str, float, np.ndarray] | None = None
    for unit, scale in BVH_UNITS.items():
        target = bvh.skeleton.offsets.reshape(-1) / scale
        betas, *_ = np.linalg.lstsq(a, target - c, rcond=None)
        error = float(np.abs(a @ betas + c - target).max())
        if best is None or error < best[0]:
            best = (error, unit, scale, betas)
    assert best is not None
    error, unit, scale, betas = best
    if error > OFFSET_TOLERANCE_M:
        raise SmplxSkeletonError(
            f"has SMPL-X joint names but its bone offsets are not those of an SMPL-X body in metres or centimetres "
            f"(best fit off by {error * 100:.1f} cm); only BVH files with SMPL-X rest offsets, as 'motioncraft "
            "export' writes them, can be read",
            path=path,
        )
    return unit, scale, betas
