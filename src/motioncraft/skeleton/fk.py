"""Batched SMPL-X forward kinematics in torch (joints only, no mesh).

SMPL-X convention: joint ``j`` rotates its subtree about its rest position; the root's world
transform is ``[R_0 | J_0]`` and ``trans`` is added to every joint afterwards, so the posed pelvis is
at ``J_0 + trans`` whatever ``root_orient`` is (the root rotates about the pelvis, not the origin).
The loop runs over the tree's 11 depth levels, each level posed for all frames and joints at once.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import NamedTuple

import torch
from torch import Tensor

from motioncraft.geometry.rotations import axis_angle_to_matrix
from motioncraft.layout import FRAME_DIM, SLICES, joint_dims
from motioncraft.skeleton.kinematic_tree import NUM_JOINTS, PARENTS, UNSTORED_JOINTS
from motioncraft.skeleton.rest_pose import hand_mean, rest_joints

__all__ = ["FKOutput", "forward_kinematics", "joint_positions", "local_axis_angle", "motion_forward_kinematics"]

#: SMPL-X joints whose rotation the 322 layout stores, and where (3 values each)
_STORED_JOINTS: tuple[int, ...] = tuple(j for j in range(NUM_JOINTS) if j not in UNSTORED_JOINTS)
_STORED_DIMS: tuple[int, ...] = tuple(d for j in _STORED_JOINTS for d in range(joint_dims(j).start, joint_dims(j).stop))
_HAND_JOINTS = slice(25, 55)


class FKOutput(NamedTuple):
    """Posed joints: world positions ``(..., 55, 3)`` and world rotations ``(..., 55, 3, 3)``."""

    positions: Tensor
    rotations: Tensor


def forward_kinematics(
    local_rotmats: Tensor, rest: Tensor, trans: Tensor | None = None, parents: tuple[int, ...] = PARENTS
) -> FKOutput:
    """Pose a skeleton from local (parent-relative) rotations.

    ``local_rotmats`` ``(..., J, 3, 3)``; ``rest`` rest joint positions ``(..., J, 3)`` and ``trans``
    ``(..., 3)``, both broadcastable to the rotations' batch shape (e.g. ``(J, 3)`` for one body).
    ``parents`` must list parents before children (SMPL-X's 55-joint tree by default).
    """
    if local_rotmats.shape[-2:] != (3, 3) or local_rotmats.shape[-3] != len(parents):
        raise ValueError(f"expected local rotations (..., {len(parents)}, 3, 3), got {tuple(local_rotmats.shape)}")
    if rest.shape[-2:] != (len(parents), 3):
        raise ValueError(f"expected rest joints (..., {len(parents)}, 3), got {tuple(rest.shape)}")
    plan = _plan(parents)
    dev = rest.device
    as_index = functools.partial(torch.tensor, dtype=torch.long, device=dev)
    order, inverse, parent_pos = as_index(plan.order), as_index(plan.inverse), as_index(plan.parent_pos)

    dtype = torch.promote_types(local_rotmats.dtype, rest.dtype)
    batch = torch.broadcast_shapes(local_rotmats.shape[:-3], rest.shape[:-2])
    # work in depth order so that every level is a contiguous slice [a, b)
    rest = rest.to(dtype).index_select(-2, order)
    offsets = rest - rest.index_select(-2, parent_pos)  # bone vectors; roots keep their position
    offsets[..., : plan.num_roots, :] = rest[..., : plan.num_roots, :]
    local = local_rotmats.to(dtype).index_select(-3, order).expand(*batch, len(parents), 3, 3)
    offsets = offsets.expand(*batch, len(parents), 3)

    rot = local.new_empty(*batch, len(parents), 3, 3)
    pos = local.new_empty(*batch, len(parents), 3)
    rot[..., : plan.num_roots, :, :] = local[..., : plan.num_roots, :, :]
    pos[..., : plan.num_roots, :] = offsets[..., : plan.num_roots, :]
    for a, b in plan.bounds[1:]:
        par = parent_pos[a:b]
        parent_rot = rot.index_select(-3, par)
        rot[..., a:b, :, :] = parent_rot @ local[..., a:b, :, :]
        pos[..., a:b, :] = pos.index_select(-2, par) + (parent_rot @ offsets[..., a:b, :, None])[..., 0]
    pos, rot = pos.index_select(-2, inverse), rot.index_select(-3, inverse)
    if trans is not None:
        pos = pos + trans.to(dtype)[..., None, :]
    return FKOutput(positions=pos, rotations=rot)


@dataclass(frozen=True)
class _Plan:
    order: tuple[int, ...]  # joints in depth order
    inverse: tuple[int, ...]  # position of each joint in ``order``
    parent_pos: tuple[int, ...]  # position of each ordered joint's parent in ``order`` (itself for roots)
    bounds: tuple[tuple[int, int], ...]  # [a, b) of each depth level in ``order``
    num_roots: int


@functools.lru_cache(maxsize=8)
def _plan(parents: tuple[int, ...]) -> _Plan:
    depth: list[int] = []
    for j, p in enumerate(parents):
        if p >= j:
            raise ValueError(f"parents must precede children; joint {j} has parent {p}")
        depth.append(0 if p < 0 else depth[p] + 1)
    levels = [[j for j, d in enumerate(depth) if d == k] for k in range(max(depth) + 1)]
    order = [j for level in levels for j in level]
    inverse = [0] * len(order)
    for i, j in enumerate(order):
        inverse[j] = i
    bounds, start = [], 0
    for level in levels:
        bounds.append((start, start + len(level)))
        start += len(level)
    parent_pos = [inverse[parents[j]] if parents[j] >= 0 else i for i, j in enumerate(order)]
    return _Plan(tuple(order), tuple(inverse), tuple(parent_pos), tuple(bounds), len(levels[0]))


def local_axis_angle(motion: Tensor, *, flat_hand_mean: bool = True) -> Tensor:
    """The 55 local joint rotations ``(..., 55, 3)`` (axis-angle) stored in a ``(..., 322)`` tensor.

    Eyes are not stored and get the identity. ``flat_hand_mean=True`` (default; AMASS and MC-Bench
    data) reads ``pose_hand`` as the finger rotations themselves; ``False`` adds SMPL-X's relaxed
    hand mean first (data saved with SMPL-X's ``flat_hand_mean=False``).
    """
    _check_motion(motion)
    aa = motion.new_zeros(*motion.shape[:-1], NUM_JOINTS, 3)
    aa[..., list(_STORED_JOINTS), :] = motion[..., list(_STORED_DIMS)].unflatten(-1, (len(_STORED_JOINTS), 3))
    if not flat_hand_mean:
        aa[..., _HAND_JOINTS, :] += hand_mean(dtype=aa.dtype, device=aa.device)
    return aa


def motion_forward_kinematics(
    motion: Tensor, *, betas_from_motion: bool = True, flat_hand_mean: bool = True
) -> FKOutput:
    """Forward kinematics of a ``(..., F, 322)`` MC-Bench motion -> positions/rotations ``(..., F, 55, ...)``.

    Uses root_orient, pose_body, pose_hand, pose_jaw, trans and (if ``betas_from_motion``, per frame)
    the 10 betas of the layout; with ``betas_from_motion=False`` the neutral body is used. Face
    expression and face shape do not move joints. See :func:`local_axis_angle` for ``flat_hand_mean``.
    """
    rotmats = axis_angle_to_matrix(local_axis_angle(motion, flat_hand_mean=flat_hand_mean))
    if betas_from_motion:
        rest = rest_joints(motion[..., SLICES["betas"]])
    else:
        rest = rest_joints(dtype=motion.dtype, device=motion.device)
    return forward_kinematics(rotmats, rest, motion[..., SLICES["trans"]])


def joint_positions(motion: Tensor, *, betas_from_motion: bool = True, flat_hand_mean: bool = True) -> Tensor:
    """World joint positions ``(..., F, 55, 3)`` in metres of a ``(..., F, 322)`` motion (SMPL-X frame, Y up)."""
    out = motion_forward_kinematics(motion, betas_from_motion=betas_from_motion, flat_hand_mean=flat_hand_mean)
    return out.positions


def _check_motion(motion: Tensor) -> None:
    if motion.shape[-1] != FRAME_DIM:
        raise ValueError(f"expected a (..., {FRAME_DIM}) MC-Bench motion tensor, got {tuple(motion.shape)}")
