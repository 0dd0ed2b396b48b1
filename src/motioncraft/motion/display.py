"""A motion in the in-browser 3D view (:mod:`motioncraft.viewer`): its world joints by forward kinematics."""

from __future__ import annotations

import math

import numpy as np
import torch

from motioncraft.geometry.rotations import axis_angle_to_matrix
from motioncraft.motion.motion import Motion
from motioncraft.skeleton import JOINT_NAMES, PARENTS, joint_positions, sole_floor_height
from motioncraft.viewer import MAX_VIEWER_FRAMES, viewer_html

__all__ = ["motion_viewer_html"]

#: +1 left, -1 right, 0 midline, per SMPL-X joint (the viewer colours the sides)
_SIDES = tuple(1 if n.startswith("left_") else -1 if n.startswith("right_") else 0 for n in JOINT_NAMES)


def motion_viewer_html(
    motion: Motion, *, height: int = 420, include_script: bool = True, title: str | None = None, start: int = 0
) -> str:
    """:func:`motioncraft.viewer.viewer_html` for ``motion``: its posed joints on the floor under its soles, the
    camera in front of its first frame; motions over :data:`~motioncraft.viewer.MAX_VIEWER_FRAMES` frames are
    decimated in time. Playback starts at frame ``start`` of ``motion``."""
    motion = motion.to("cpu")
    step = max(1, math.ceil(motion.num_frames / MAX_VIEWER_FRAMES))
    data = motion.data.detach().to(torch.float64)[::step]
    joints = joint_positions(data)
    return viewer_html(
        joints.numpy(),
        PARENTS,
        motion.fps / step,
        sides=_SIDES,
        floor_y=sole_floor_height(data, joints),
        yaw=_facing(data[0, :3]),
        start=start // step,
        height=height,
        include_script=include_script,
        title=title,
    )


def _facing(root_orient: torch.Tensor) -> float:
    """Yaw (radians about +Y) of the body's forward axis +Z at the first frame, so the camera starts in front."""
    forward = axis_angle_to_matrix(root_orient).numpy() @ np.array([0.0, 0.0, 1.0])
    return float(math.atan2(forward[0], forward[2]))
