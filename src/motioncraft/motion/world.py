"""Turning a motion's whole world: the up-axis change between Z-up files (AMASS) and MotionCraft's Y-up frame.

MotionCraft's world is the SMPL-X model frame: metres, **+Y up**, a body at rest faces +Z and its left is +X
(BEAT2 and the MC-Bench datasets use it too). AMASS is **+Z up** (its capture rooms' floor is the XY plane):
a person standing in an AMASS file has ``root_orient`` near ``(pi/2, 0, 0)``, the +90 degrees about X that
turn the model's +Y onto the world's +Z.

A world rotation ``G`` moves every posed joint ``p`` to ``G p``. SMPL-X rotates the root about the rest pelvis
``J_0`` (the posed pelvis is at ``J_0 + trans`` whatever ``root_orient`` is), so the motion in the turned world
has ``root_orient' = G * root_orient`` and ``trans' = G (J_0 + trans) - J_0``, with ``J_0`` the rest pelvis of
each frame's betas. Body, hands, jaw, face and betas are unchanged; the floor height is kept.
"""

from __future__ import annotations

import torch

from motioncraft.motion.layout import SLICES
from motioncraft.motion.motion import Motion

__all__ = ["Y_UP_TO_Z_UP", "Z_UP_TO_Y_UP", "rotate_world", "y_up_to_z_up", "z_up_to_y_up"]

#: Z-up -> Y-up: -90 degrees about X, ``(x, y, z) -> (x, z, -y)`` (as a matrix, exact)
Z_UP_TO_Y_UP = ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, -1.0, 0.0))
#: Y-up -> Z-up: +90 degrees about X, ``(x, y, z) -> (x, -z, y)``; the inverse of :data:`Z_UP_TO_Y_UP`
Y_UP_TO_Z_UP = ((1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0))


def rotate_world(data: torch.Tensor, rotation: torch.Tensor | tuple) -> torch.Tensor:
    """``(..., F, 322)`` motion values in a world turned by the ``(3, 3)`` rotation matrix (module docstring).

    Computed in float64 and returned in ``data``'s dtype and device; ``data`` is not modified. The root
    rotations are composed by nanomanifold's ``SO3`` (quaternions, shortest arc; checked against scipy in the
    tests): the SMPL-X rest pose (mannequin) imports it anyway, while roma imports ``torch._dynamo`` and scipy's
    ``Rotation`` loads ``scipy.spatial`` (about a second each on a 2-core CPU), so writing an AMASS file stays cheap.
    """
    from nanomanifold import SO3

    from motioncraft.skeleton.rest_pose import rest_joints  # here: motioncraft.skeleton imports this package

    out = data.detach().to(torch.float64).clone()
    turn = torch.as_tensor(rotation, dtype=torch.float64, device=out.device)
    pelvis = rest_joints(out[..., SLICES["betas"]])[..., 0, :]
    world_pelvis = pelvis + out[..., SLICES["trans"]]
    out[..., SLICES["trans"]] = world_pelvis @ turn.T - pelvis
    root = out[..., SLICES["root_orient"]]
    turned = SO3.multiply(SO3.conversions.from_rotmat_to_quat(turn), SO3.conversions.from_axis_angle_to_quat(root))
    out[..., SLICES["root_orient"]] = SO3.conversions.from_quat_to_axis_angle(turned)
    return out.to(data.dtype)


def z_up_to_y_up(motion: Motion) -> Motion:
    """The same motion recorded in a Z-up world (AMASS), expressed in MotionCraft's Y-up world."""
    return _turned(motion, Z_UP_TO_Y_UP)


def y_up_to_z_up(motion: Motion) -> Motion:
    """The same motion expressed in a Z-up world (AMASS), from MotionCraft's Y-up world."""
    return _turned(motion, Y_UP_TO_Z_UP)


def _turned(motion: Motion, rotation: tuple) -> Motion:
    assert motion.present is not None  # Motion.__post_init__ turns None into the all-present mask
    return Motion(rotate_world(motion.data, rotation), motion.fps, motion.present.clone(), dict(motion.meta))
