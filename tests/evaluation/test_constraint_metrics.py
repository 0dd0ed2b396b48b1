"""Constraint metrics: zero when met, the right distance when not, a jump shows at its seam."""

from __future__ import annotations

import math

import torch

from motioncraft.evaluation.constraints import (
    boundaries,
    boundary_jerk,
    foot_skating_ratio,
    joint_target_error,
    keyframe_error,
    root_path_error,
)
from motioncraft.motion.layout import FRAME_DIM, SLICES
from motioncraft.skeleton.fk import joint_positions

TX, TZ = SLICES["trans"].start, SLICES["trans"].start + 2


def smooth_motion(frames: int = 60) -> torch.Tensor:
    t = torch.arange(frames, dtype=torch.float64)[:, None] / 30.0
    data = 0.2 * torch.sin(2 * math.pi * 0.5 * t + torch.linspace(0, 6, FRAME_DIM)[None])
    data[:, SLICES["betas"]] = 0.0
    data[:, TX] = 0.5 * t[:, 0]
    data[:, TZ] = 0.0
    return data.float()


def test_errors_are_zero_when_met_and_the_distance_otherwise():
    m = smooth_motion()
    assert keyframe_error(m, m, [0, 10]) == 0.0
    shifted = m.clone()
    shifted[:, TX] += 0.3  # every joint moves 0.3 m
    assert abs(keyframe_error(shifted, m, [5]) - 0.3) < 1e-6
    points = m[[0, 30]][:, [TX, TZ]]
    assert root_path_error(m, points, [0, 30]) < 1e-9
    assert abs(root_path_error(shifted, points, [0, 30]) - 0.3) < 1e-6
    wrist = joint_positions(m[20])[21]
    target = (wrist + torch.tensor([0.0, 0.04, 0.03])).tolist()
    assert abs(joint_target_error(m, [(20, 21, target)])[0] - 0.05) < 1e-5


def test_a_jump_at_a_seam_stands_out_against_the_interior():
    m = smooth_motion()
    seam, interior = boundary_jerk(m, [30])
    assert seam < 2 * interior  # smooth: the seam looks like everywhere else
    jumped = m.clone()
    jumped[30:, SLICES["pose_body"]] += 0.3
    seam, interior = boundary_jerk(jumped, [30])
    assert seam > 10 * interior
    assert boundaries(torch.tensor([True, True, False, False, True])) == [2, 4]


def test_a_sliding_grounded_foot_skates():
    still = torch.zeros(60, FRAME_DIM)  # the rest pose, standing still
    from motioncraft.evaluation.metrics.sanity import sole_heights

    data = still.double()[None]
    floor = float(sole_heights(data, joint_positions(data)).min())
    assert foot_skating_ratio(still, floor=floor) == 0.0
    sliding = still.clone()
    sliding[:, TX] = torch.arange(60) * 0.05  # 1.5 m/s with the feet on the floor
    assert foot_skating_ratio(sliding, floor=floor) > 0.9
