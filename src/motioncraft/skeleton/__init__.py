"""The SMPL-X skeleton: kinematic tree, licence-free rest pose, forward kinematics, foot contacts."""

from motioncraft.skeleton.contact import (
    CONTACT_JOINTS,
    CONTACT_NAMES,
    floor_height,
    foot_contacts,
    foot_heights,
    foot_speeds,
    ground,
    sole_floor_height,
)
from motioncraft.skeleton.fk import (
    FKOutput,
    forward_kinematics,
    joint_positions,
    local_axis_angle,
    motion_forward_kinematics,
)
from motioncraft.skeleton.kinematic_tree import (
    BONES,
    DEPTH_LEVELS,
    JOINT_GROUPS,
    JOINT_INDEX,
    JOINT_NAMES,
    LEFT_RIGHT,
    NUM_JOINTS,
    PARENTS,
    joint_group,
    joint_index,
)
from motioncraft.skeleton.rest_pose import NUM_SHAPE_BETAS, Stature, hand_mean, rest_joints, rest_stature

__all__ = [
    "BONES",
    "CONTACT_JOINTS",
    "CONTACT_NAMES",
    "DEPTH_LEVELS",
    "JOINT_GROUPS",
    "JOINT_INDEX",
    "JOINT_NAMES",
    "LEFT_RIGHT",
    "NUM_JOINTS",
    "NUM_SHAPE_BETAS",
    "PARENTS",
    "FKOutput",
    "Stature",
    "floor_height",
    "foot_contacts",
    "foot_heights",
    "foot_speeds",
    "forward_kinematics",
    "ground",
    "sole_floor_height",
    "hand_mean",
    "joint_group",
    "joint_index",
    "joint_positions",
    "local_axis_angle",
    "motion_forward_kinematics",
    "rest_joints",
    "rest_stature",
]
