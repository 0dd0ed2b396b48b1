"""Floor estimation, foot heights, foot-contact labels and grounding for posed SMPL-X joints.

All functions take world joint positions ``(..., F, 55, 3)`` (metres, frames on axis -3) and an
``up_axis`` (1 = Y, SMPL-X/BEAT2/AMASS-as-converted; 2 for Z-up data). The *floor* is estimated at the
level of the lowest foot **joints**, as HumanML3D does, not at the sole: in the neutral SMPL-X rest
pose the toe (``*_foot``) joints are 1.8 cm and the ankles 7.6 cm above the soles (see
:func:`motioncraft.skeleton.rest_pose.rest_stature` to convert). The four contact joints are, in
order, left ankle, left foot (toe), right ankle, right foot.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor

from motioncraft.layout import FPS, SLICES
from motioncraft.skeleton.fk import joint_positions
from motioncraft.skeleton.kinematic_tree import JOINT_GROUPS, JOINT_INDEX, JOINT_NAMES, NUM_JOINTS
from motioncraft.skeleton.rest_pose import rest_joints, rest_stature

__all__ = [
    "CONTACT_JOINTS",
    "CONTACT_NAMES",
    "DEFAULT_FLOOR_QUANTILE",
    "DEFAULT_HEIGHT_THRESH",
    "DEFAULT_VELOCITY_THRESH",
    "floor_height",
    "foot_contacts",
    "foot_heights",
    "foot_speeds",
    "ground",
    "sole_floor_height",
]

CONTACT_JOINTS: tuple[int, ...] = JOINT_GROUPS["feet"]
CONTACT_NAMES: tuple[str, ...] = tuple(JOINT_NAMES[j] for j in CONTACT_JOINTS)

#: Quantile over frames of the per-frame lowest foot joint: robust to a few frames of capture
#: noise or interpenetration below the real floor, while 5% of frames on the ground suffice.
DEFAULT_FLOOR_QUANTILE = 0.05
#: Height above the floor (m) under which a joint may be in contact, per contact joint. The ankle
#: stands ~6 cm above the toe joints when the foot is flat, so it gets 10 cm; toes get 5 cm.
DEFAULT_HEIGHT_THRESH: tuple[float, ...] = (0.10, 0.05, 0.10, 0.05)
#: Speed (m/s) under which a joint may be in contact: 1.7 cm a frame at 30 fps, above mocap jitter
#: and slow pivots, well below swing-phase foot speeds (2-5 m/s).
DEFAULT_VELOCITY_THRESH = 0.5


def _check(joints: Tensor, up_axis: int = 1) -> None:
    if joints.ndim < 3 or joints.shape[-2:] != (NUM_JOINTS, 3):
        raise ValueError(f"expected joint positions (..., F, {NUM_JOINTS}, 3), got {tuple(joints.shape)}")
    if up_axis not in (0, 1, 2):
        raise ValueError(f"up_axis must be 0, 1 or 2, got {up_axis}")


def floor_height(joints: Tensor, up_axis: int = 1, quantile: float = DEFAULT_FLOOR_QUANTILE) -> Tensor:
    """Floor level ``(...,)`` of each sequence: the ``quantile`` over frames of the lowest foot joint."""
    _check(joints, up_axis)
    lowest = joints[..., list(CONTACT_JOINTS), up_axis].amin(-1)  # (..., F)
    return torch.quantile(lowest, quantile, dim=-1)


def sole_floor_height(data: Tensor, joints: Tensor | None = None) -> float:
    """Floor height (y) under the soles of a ``(F, 322)`` motion: the foot-joint floor estimate of
    :func:`floor_height` lowered by the toe joint's rest height above the sole.

    ``joints``: the motion's world joints ``(F, 55, 3)`` if already computed.
    """
    joints = joint_positions(data) if joints is None else joints
    betas = data[:, SLICES["betas"]].mean(0)
    toe_clearance = rest_joints(betas)[JOINT_INDEX["left_foot"], 1] - rest_stature(betas).sole
    return float(floor_height(joints) - toe_clearance)


def foot_heights(
    joints: Tensor, floor: Tensor | float | None = None, up_axis: int = 1, quantile: float = DEFAULT_FLOOR_QUANTILE
) -> Tensor:
    """Heights ``(..., F, 4)`` of the contact joints above ``floor`` (estimated with :func:`floor_height` if None)."""
    _check(joints, up_axis)
    if floor is None:
        floor = floor_height(joints, up_axis, quantile)
    floor = torch.as_tensor(floor, dtype=joints.dtype, device=joints.device)
    return joints[..., list(CONTACT_JOINTS), up_axis] - floor[..., None, None]


def foot_speeds(joints: Tensor, fps: float = FPS) -> Tensor:
    """Speeds ``(..., F, 4)`` in m/s of the contact joints (central differences, one-sided at the ends)."""
    _check(joints)
    feet = joints[..., list(CONTACT_JOINTS), :]
    if feet.shape[-3] < 2:
        return feet.new_zeros(feet.shape[:-1])
    (velocity,) = torch.gradient(feet, spacing=1.0 / fps, dim=-3)
    return torch.linalg.vector_norm(velocity, dim=-1)


def foot_contacts(
    joints: Tensor,
    fps: float = FPS,
    height_thresh: float | Sequence[float] = DEFAULT_HEIGHT_THRESH,
    velocity_thresh: float | None = DEFAULT_VELOCITY_THRESH,
    *,
    floor: Tensor | float | None = None,
    up_axis: int = 1,
) -> Tensor:
    """Boolean contact labels ``(..., F, 4)`` for left ankle, left toe, right ankle, right toe.

    A joint is in contact when it is below its height threshold above the floor and (unless
    ``velocity_thresh`` is None) slower than ``velocity_thresh`` m/s. ``height_thresh`` is one value
    or one per contact joint. See the module constants for the defaults and why.
    """
    heights = foot_heights(joints, floor, up_axis)
    thresh = torch.as_tensor(height_thresh, dtype=heights.dtype, device=heights.device)
    if thresh.numel() not in (1, len(CONTACT_JOINTS)):
        raise ValueError(f"height_thresh needs 1 or {len(CONTACT_JOINTS)} values, got {thresh.numel()}")
    contact = heights < thresh
    if velocity_thresh is not None:
        contact &= foot_speeds(joints, fps) < velocity_thresh
    return contact


def ground(joints: Tensor, up_axis: int = 1, quantile: float = DEFAULT_FLOOR_QUANTILE, height: float = 0.0) -> Tensor:
    """Shift each sequence along ``up_axis`` so its estimated floor lies at ``height`` (default 0).

    The floor is at foot-joint level; pass e.g. the toe-above-sole distance as ``height`` to stand the
    soles on 0 instead. To move a motion's ``trans`` by the same amount use
    ``height - floor_height(joints)``.
    """
    shift = height - floor_height(joints, up_axis, quantile)
    offset = torch.zeros(3, dtype=joints.dtype, device=joints.device)
    offset[up_axis] = 1.0
    return joints + shift[..., None, None, None] * offset
