"""Geometry helpers: rotation representations and conversions (torch, built on roma)."""

from motioncraft.geometry.rotations import (
    ROT6D_CONVENTIONS,
    Rot6D,
    axis_angle_to_matrix,
    axis_angle_to_quaternion,
    axis_angle_to_rot6d,
    compose_axis_angle,
    matrix_to_axis_angle,
    matrix_to_quaternion,
    matrix_to_rot6d,
    quaternion_to_axis_angle,
    quaternion_to_matrix,
    rot6d_to_axis_angle,
    rot6d_to_matrix,
    slerp_axis_angle,
    wxyz_to_xyzw,
    xyzw_to_wxyz,
)

__all__ = [
    "ROT6D_CONVENTIONS",
    "Rot6D",
    "axis_angle_to_matrix",
    "axis_angle_to_quaternion",
    "axis_angle_to_rot6d",
    "compose_axis_angle",
    "matrix_to_axis_angle",
    "matrix_to_quaternion",
    "matrix_to_rot6d",
    "quaternion_to_axis_angle",
    "quaternion_to_matrix",
    "rot6d_to_axis_angle",
    "rot6d_to_matrix",
    "slerp_axis_angle",
    "wxyz_to_xyzw",
    "xyzw_to_wxyz",
]
