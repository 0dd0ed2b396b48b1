"""Deterministic motion features for FID_B (whole body) and FID_H (hands); no learned weights.

The paper follows EMAGE, whose FIDs use a VAE encoder trained by the BEAT2 authors; those weights are not
available offline, so MC-Bench's FID_B / FID_H here are Fréchet distances between distributions of
kinematic statistics computed by forward kinematics (:func:`motioncraft.skeleton.motion_forward_kinematics`)
on the NEUTRAL body (betas ignored, so body shape, which the paper's models copy from the ground truth,
cannot move the score). One sample is one sequence or window; its feature is the masked mean and the
masked (population) standard deviation over its valid frames of the per-frame descriptors below.

``body`` (FID_B, 178 values) - the 22 SMPL-X body joints and the root trajectory, in the pelvis' heading
frame (the yaw of the pelvis' forward axis removed, Y up):

* pose (64 per frame): positions of joints 1..21 relative to the pelvis (63), pelvis height (1);
* motion (25 per transition): speeds of joints 0..21 in m/s (22), pelvis horizontal velocity in the
  heading frame in m/s (2), yaw rate in rad/s (1).

``hands`` (FID_H, 240 values) - the 30 finger joints in their wrist's frame, so only the finger articulation
counts (the arm's motion is FID_B's):

* pose (90 per frame): finger joint positions relative to the wrist, rotated into the wrist frame;
* motion (30 per transition): speeds of those wrist-frame positions in m/s.

Inputs are raw (denormalised) ``(B, F, 322)`` motions at 30 fps with a ``frame_mask (B, F)``; every sequence
needs at least 2 valid frames. Standardise with :class:`~motioncraft.evaluation.metrics.FrechetDistance`'s
``standardize=True, min_std=FEATURE_SETS[kind].resolution`` (one transform from the real set, its std floored
at what the features resolve): the values have mixed units, and real sets hold some of them constant.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

import torch
from torch import Tensor

from motioncraft.motion.layout import FPS, FRAME_DIM
from motioncraft.skeleton import motion_forward_kinematics

__all__ = [
    "FEATURE_SETS",
    "FeatureSet",
    "body_features",
    "body_frame_features",
    "hand_features",
    "hand_frame_features",
    "masked_mean_std",
    "motion_features",
]

_BODY = list(range(22))
_WRISTS = (20, 21)
_FINGERS = (list(range(25, 40)), list(range(40, 55)))


def _yaw(rotations: Tensor) -> Tensor:
    """Heading ``(..., F)``: yaw of the pelvis' forward (+z) axis about +Y."""
    forward = rotations[..., 0, :, 2]
    return torch.atan2(forward[..., 0], forward[..., 2])


def _rotate_y(v: Tensor, angle: Tensor) -> Tensor:
    """Rotate vectors ``(..., 3)`` about +Y by ``angle`` (broadcast over the leading dims)."""
    c, s = torch.cos(angle), torch.sin(angle)
    x, y, z = v.unbind(-1)
    return torch.stack([c * x + s * z, y, -s * x + c * z], dim=-1)


def _check(motion: Tensor) -> None:
    if motion.dim() != 3 or motion.shape[-1] != FRAME_DIM or motion.shape[1] < 2:
        raise ValueError(f"expected raw motions (B, F >= 2, {FRAME_DIM}), got {tuple(motion.shape)}")


def body_frame_features(motion: Tensor, fps: float = FPS) -> tuple[Tensor, Tensor]:
    """Per-frame body pose ``(B, F, 64)`` and per-transition body motion ``(B, F - 1, 25)`` descriptors."""
    _check(motion)
    fk = motion_forward_kinematics(motion.double(), betas_from_motion=False)
    pos, yaw = fk.positions[..., _BODY, :], _yaw(fk.rotations)
    local = _rotate_y(pos[..., 1:, :] - pos[..., :1, :], -yaw[..., None])
    pose = torch.cat([local.flatten(-2), pos[..., 0, 1:2]], dim=-1)
    speeds = (pos[:, 1:] - pos[:, :-1]).norm(dim=-1) * fps
    root_step = _rotate_y(pos[:, 1:, 0] - pos[:, :-1, 0], -yaw[:, :-1])
    turn = yaw[:, 1:] - yaw[:, :-1]
    turn = torch.atan2(torch.sin(turn), torch.cos(turn)) * fps
    moving = torch.cat([speeds, root_step[..., [0, 2]] * fps, turn[..., None]], dim=-1)
    return pose, moving


def hand_frame_features(motion: Tensor, fps: float = FPS) -> tuple[Tensor, Tensor]:
    """Per-frame finger pose ``(B, F, 90)`` and per-transition finger speeds ``(B, F - 1, 30)`` in the wrist frames."""
    _check(motion)
    fk = motion_forward_kinematics(motion.double(), betas_from_motion=False)
    hands = []
    for wrist, fingers in zip(_WRISTS, _FINGERS, strict=True):  # two hands
        offset = fk.positions[..., fingers, :] - fk.positions[..., wrist : wrist + 1, :]
        # R_wrist^T (p - p_wrist): row vector times R
        hands.append(torch.einsum("bfjk,bfkl->bfjl", offset, fk.rotations[..., wrist, :, :]))
    local = torch.cat(hands, dim=-2)
    speeds = (local[:, 1:] - local[:, :-1]).norm(dim=-1) * fps
    return local.flatten(-2), speeds


def masked_mean_std(x: Tensor, mask: Tensor) -> Tensor:
    """``(B, 2 D)``: masked mean and population std over the frames of ``x (B, T, D)`` where ``mask (B, T)``."""
    w = mask.to(x.dtype)[..., None]
    count = w.sum(1)
    if (count < 1).any():
        raise ValueError("every sequence needs at least 2 valid frames for motion features")
    mean = (x * w).sum(1) / count
    var = ((x - mean[:, None]) ** 2 * w).sum(1) / count
    return torch.cat([mean, var.clamp_min(0).sqrt()], dim=-1)


def _sequence_features(frame_fn: Callable[[Tensor], tuple[Tensor, Tensor]]):
    def features(motion: Tensor, frame_mask: Tensor | None = None) -> Tensor:
        _check(motion)
        b, f = motion.shape[:2]
        mask = torch.ones(b, f, dtype=torch.bool, device=motion.device) if frame_mask is None else frame_mask.bool()
        pose, moving = frame_fn(motion)
        transitions = mask[:, 1:] & mask[:, :-1]
        return torch.cat([masked_mean_std(pose, mask), masked_mean_std(moving, transitions)], dim=-1).float()

    return features


@dataclass(frozen=True)
class FeatureSet:
    """A named sequence-feature extractor: ``fn(motion (B, F, 322), frame_mask (B, F)) -> (B, dim)``.

    ``resolution`` is the smallest spread the features resolve (metres, m/s, rad/s): FID floors the real
    set's per-dimension std at it when z-scoring, so a dimension the real motions hold constant (a speaker's
    root that never moves) weighs a difference of one ``resolution`` as one standard deviation instead of
    blowing it up by 1/std.
    """

    name: str
    dim: int
    fn: Callable[..., Tensor]
    description: str
    resolution: float


body_features = _sequence_features(body_frame_features)
body_features.__doc__ = "FID_B features ``(B, 178)`` of raw motions ``(B, F, 322)`` (see the module docstring)."
hand_features = _sequence_features(hand_frame_features)
hand_features.__doc__ = "FID_H features ``(B, 240)`` of raw motions ``(B, F, 322)`` (see the module docstring)."

#: The feature sets by name (what ``FID_B`` and ``FID_H`` are computed on).
FEATURE_SETS: Mapping[str, FeatureSet] = MappingProxyType(
    {
        # 1 mm, 1 mm/s, 1 mrad/s for the body; a quarter of that for the fingers (joints 2-4 cm apart)
        "body": FeatureSet("body", 2 * (64 + 25), body_features, "FID_B: body joints and root trajectory", 1e-3),
        "hands": FeatureSet("hands", 2 * (90 + 30), hand_features, "FID_H: finger joints in the wrist frames", 2.5e-4),
    }
)


def motion_features(motion: Tensor, frame_mask: Tensor | None = None, kind: str = "body") -> Tensor:
    """Sequence features of ``kind`` (``"body"`` for FID_B, ``"hands"`` for FID_H), ``(B, FEATURE_SETS[kind].dim)``."""
    try:
        feature_set = FEATURE_SETS[kind]
    except KeyError:
        raise ValueError(f"unknown motion feature set {kind!r}; expected one of {', '.join(FEATURE_SETS)}") from None
    return feature_set.fn(motion, frame_mask)
