"""How well a generated motion meets its constraints (:mod:`motioncraft.generation.constraints`), in metres.

* :func:`keyframe_error`: mean world-space joint error at the keyed frames;
* :func:`root_path_error`: mean ground-plane distance of the root to the path's points;
* :func:`joint_target_error`: distance of each targeted joint to its target;
* :func:`boundary_jerk`: joint jerk at the frames where constrained and generated frames meet vs the 99th
  percentile of the jerk elsewhere (a seam that jumps shows as boundary jerk far above the interior's);
* :func:`foot_skating_ratio`: the share of frame pairs in which a grounded toe slides (GMD's test, the one
  ``motioncraft eval`` reports, :func:`motioncraft.evaluation.metrics.sanity.foot_skating`).

``benchmarks/bench_constraints.py`` reports them on the synthetic dataset (benchmarks/RESULTS.md).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor

from motioncraft.evaluation.metrics.sanity import foot_skating, joint_jerks, sole_heights
from motioncraft.motion.layout import FPS, SLICES
from motioncraft.skeleton.fk import joint_positions
from motioncraft.skeleton.kinematic_tree import UNSTORED_JOINTS

#: joints scored for keyframes: every joint the layout poses (the eyes are not stored)
SCORED_JOINTS: tuple[int, ...] = tuple(j for j in range(55) if j not in UNSTORED_JOINTS)


def keyframe_error(motion: Tensor, reference: Tensor, frames: Sequence[int]) -> float:
    """Mean joint distance (m) between ``motion`` and ``reference`` ``(F, 322)`` at ``frames`` (the same frames of both)."""
    idx = list(frames)
    a = joint_positions(motion[idx].double())[:, list(SCORED_JOINTS)]
    b = joint_positions(reference[idx].double())[:, list(SCORED_JOINTS)]
    return float((a - b).norm(dim=-1).mean())


def root_path_error(motion: Tensor, points: Tensor, frames: Sequence[int]) -> float:
    """Mean ground-plane distance (m) of the root translation at ``frames`` to ``points`` ``(K, 2)`` (x, z)."""
    trans = motion[list(frames)][:, [SLICES["trans"].start, SLICES["trans"].start + 2]].double()
    return float((trans - points.double()).norm(dim=-1).mean())


def joint_target_error(motion: Tensor, targets: Sequence[tuple[int, int, Sequence[float]]]) -> list[float]:
    """Distance (m) of joint ``j`` at frame ``f`` to its target, for each ``(f, j, xyz)``."""
    out = []
    for f, j, xyz in targets:
        at = joint_positions(motion[f : f + 1].double())[0, j]
        out.append(float((at - torch.tensor(list(xyz), dtype=torch.float64)).norm()))
    return out


def boundaries(constrained: Tensor) -> list[int]:
    """Frames where ``constrained`` ``(F,)`` bool switches (the first frame of each new run), excluding frame 0."""
    change = constrained[1:] != constrained[:-1]
    return [int(i) + 1 for i in change.nonzero()[:, 0]]


def boundary_jerk(motion: Tensor, seams: Sequence[int], reach: int = 2, fps: float = FPS) -> tuple[float, float]:
    """``(max jerk within reach of a seam, 99th percentile of the jerk elsewhere)`` in m/s³ (body joints, mean).

    Jerk sample ``t`` spans frames ``t .. t + 3``; the samples touching a seam's ``reach`` frames either side
    count as the seam's.
    """
    joints = joint_positions(motion.double())[None]
    jerk, _ = joint_jerks(joints, fps=fps)
    per_frame = jerk[0].mean(-1)  # (F - 3,)
    near = torch.zeros(per_frame.shape[0], dtype=torch.bool)
    for s in seams:
        near[max(0, s - 3 - reach) : max(0, s + reach + 1)] = True
    seam = float(per_frame[near].max()) if bool(near.any()) else float("nan")
    interior = float(torch.quantile(per_frame[~near], 0.99)) if bool((~near).any()) else float("nan")
    return seam, interior


def foot_skating_ratio(motion: Tensor, floor: float = 0.0, fps: float = FPS) -> float:
    """Share of frame pairs in which a toe near the floor slides (see :func:`~motioncraft.evaluation.metrics.sanity.foot_skating`)."""
    data = motion.double()[None]
    joints = joint_positions(data)
    skating, valid = foot_skating(joints, sole_heights(data, joints), floor=floor, fps=fps)
    return float(skating.sum() / valid.sum().clamp_min(1))
