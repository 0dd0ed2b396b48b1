"""Fingers, jaw and facial expression channels and their MC-Bench values.

Hands are driven by three weights per hand: ``grip`` (0 flat, 1 fist), ``point`` (blend towards an
index-finger point) and ``spread`` (fingers fanned apart); the hand pose is a linear blend of per-joint
axis-angle templates, which is exact enough because each template joint turns about a single axis.
Values are absolute SMPL-X finger rotations (0 = flat hand, ``flat_hand_mean=True``), left hand first.
The jaw opens about +x; ``expr_0``..``expr_4`` drive the first five FLAME expression coefficients.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

import numpy as np

from motioncraft.data.synth.body import SIDES, channel_matrix
from motioncraft.motion.layout import NUM_HAND_JOINTS, SLICES, joint_dims

NUM_EXPR_CHANNELS = 5
#: Rest value of every hand and face channel (a relaxed, slightly curled hand; closed mouth; neutral face).
FACE_HAND_CHANNELS: Mapping[str, float] = MappingProxyType(
    {f"{s}_{k}": v for s in SIDES for k, v in (("grip", 0.3), ("point", 0.0), ("spread", 0.0))}
    | {"jaw": 0.03}
    | {f"expr_{i}": 0.0 for i in range(NUM_EXPR_CHANNELS)}
)

_FINGERS = ("index", "middle", "pinky", "ring", "thumb")  # SMPL-X order within a hand
# flexion of the left hand's fingers curls them towards the palm (-y in the rest T-pose): about -z;
# the thumb curls across the palm about an axis between +x and -z
_FLEX_AXIS = {f: np.array([0.0, 0.0, -1.0]) for f in _FINGERS[:4]} | {"thumb": np.array([0.6, 0.0, -0.8])}
_SPREAD_AXIS = np.array([0.0, 1.0, 0.0])


def _template(
    flexion: Mapping[str, tuple[float, float, float]], spread: Mapping[str, float] | None = None
) -> np.ndarray:
    """Left-hand axis-angles ``(15, 3)`` from per-finger flexion of the three segments (degrees)."""
    out = np.zeros((NUM_HAND_JOINTS, 3))
    for f, finger in enumerate(_FINGERS):
        for k, deg in enumerate(flexion.get(finger, (0.0, 0.0, 0.0))):
            out[3 * f + k] = _FLEX_AXIS[finger] * np.deg2rad(deg)
        if spread is not None:
            out[3 * f] += _SPREAD_AXIS * np.deg2rad(spread.get(finger, 0.0))
    out.flags.writeable = False
    return out


_FIST = _template(
    {"index": (80, 95, 55), "middle": (85, 95, 55), "ring": (85, 95, 55), "pinky": (85, 90, 50), "thumb": (40, 25, 35)}
)
_POINT = _template(
    {"middle": (85, 95, 55), "ring": (85, 95, 55), "pinky": (85, 90, 50), "thumb": (45, 25, 30), "index": (2, 2, 0)}
)
# palm down with the thumb forward: the index fans towards +z (negative y-rotation), the pinky towards -z
_SPREAD = _template({}, {"index": -12.0, "middle": -3.0, "ring": 8.0, "pinky": 16.0, "thumb": -15.0})


def hand_pose(grip: np.ndarray, point: np.ndarray, spread: np.ndarray) -> np.ndarray:
    """Left-hand axis-angles ``(F, 15, 3)`` for per-frame weights (each ``(F,)``)."""
    curled = grip[:, None, None] * _FIST
    return curled + point[:, None, None] * (_POINT - curled) + spread[:, None, None] * _SPREAD


def mirror_hand(left: np.ndarray) -> np.ndarray:
    """The right hand's axis-angles for a left-hand pose (reflection x -> -x)."""
    return left * np.array([1.0, -1.0, -1.0])


def face_hand_values(tracks: Mapping[str, np.ndarray], num_frames: int, frames: np.ndarray) -> None:
    """Write fingers, jaw and expression of ``tracks`` into ``frames`` ``(F, 322)`` in place."""
    known = {k: v for k, v in tracks.items() if k in FACE_HAND_CHANNELS}
    values = channel_matrix(known, num_frames, FACE_HAND_CHANNELS)
    col = {name: values[:, i] for i, name in enumerate(FACE_HAND_CHANNELS)}
    left = hand_pose(col["l_grip"], col["l_point"], col["l_spread"])
    right = mirror_hand(hand_pose(col["r_grip"], col["r_point"], col["r_spread"]))
    hands = np.concatenate([left, right], axis=1).reshape(num_frames, -1)
    frames[:, SLICES["pose_hand"]] = hands
    jaw = joint_dims(22)
    frames[:, jaw.start] = col["jaw"]
    expr = SLICES["face_expr"]
    frames[:, expr.start : expr.start + NUM_EXPR_CHANNELS] = np.stack(
        [col[f"expr_{i}"] for i in range(NUM_EXPR_CHANNELS)], axis=1
    )
