"""Rotation-correct frame-rate conversion of MC-Bench motion tensors.

Axis-angle slots (root orientation, body, fingers, jaw) are interpolated per joint along the
shortest arc on SO(3) (slerp), everything else (translation, face, betas) linearly. Linear
interpolation of axis-angle vectors is wrong near the ±π wrap, where two nearby rotations have
almost opposite vectors.

Frame rule: output frame ``k`` sits at time ``k / dst_fps``; frames are emitted for every ``k``
whose time does not pass the last source frame's time ``(F - 1) / src_fps``, so the output has
``floor((F - 1) * dst_fps / src_fps) + 1`` frames and both sequences start at time 0.
"""

from __future__ import annotations

import math
from fractions import Fraction

import torch

from motioncraft.motion.layout import FRAME_DIM, ROTATION_SLICES, SLICES

_ROT_DIMS: tuple[int, ...] = tuple(i for name in ROTATION_SLICES for i in range(SLICES[name].start, SLICES[name].stop))
_LIN_DIMS: tuple[int, ...] = tuple(sorted(set(range(FRAME_DIM)) - set(_ROT_DIMS)))


def resampled_length(num_frames: int, src_fps: float, dst_fps: float) -> int:
    """Number of output frames :func:`resample_motion` produces (exact rational arithmetic)."""
    src_fps, dst_fps = _as_fps("src_fps", src_fps), _as_fps("dst_fps", dst_fps)
    if num_frames < 1:
        raise ValueError(f"cannot resample a motion with {num_frames} frames")
    return math.floor((num_frames - 1) * Fraction(dst_fps) / Fraction(src_fps)) + 1


def resample_motion(data: torch.Tensor, src_fps: float, dst_fps: float) -> torch.Tensor:
    """Resample ``(..., F, 322)`` motion from ``src_fps`` to ``dst_fps`` (see the module docstring).

    Equal rates return a bit-exact copy; output frames that coincide with a source frame (e.g. every
    frame of 120 -> 30 fps) are copied bit-exactly too. Interpolation runs in float64 on the CPU (some
    accelerators have no float64) and the result has the input's dtype and device.
    """
    if data.ndim < 2 or data.shape[-1] != FRAME_DIM:
        raise ValueError(f"expected a (..., F, {FRAME_DIM}) motion tensor, got {tuple(data.shape)}")
    num_out = resampled_length(data.shape[-2], src_fps, dst_fps)
    src_fps, dst_fps = _as_fps("src_fps", src_fps), _as_fps("dst_fps", dst_fps)
    if src_fps == dst_fps:
        return data.clone()

    # Source position of each output frame, as (k * src) / dst so exact hits stay exact.
    pos = torch.arange(num_out, dtype=torch.float64) * src_fps / dst_fps
    i0 = pos.floor().long().clamp_(max=data.shape[-2] - 1)
    i1 = (i0 + 1).clamp_(max=data.shape[-2] - 1)
    w = (pos - i0.to(torch.float64)).clamp_(0.0, 1.0)

    x = data.to("cpu", torch.float64)
    x0 = x.index_select(-2, i0)
    x1 = x.index_select(-2, i1)
    out = torch.empty_like(x0)

    lin = torch.tensor(_LIN_DIMS)
    out[..., lin] = torch.lerp(x0[..., lin], x1[..., lin], w[:, None])

    rot = torch.tensor(_ROT_DIMS)
    r0 = x0[..., rot].unflatten(-1, (-1, 3))
    r1 = x1[..., rot].unflatten(-1, (-1, 3))
    # imported here: roma pulls in torch._dynamo (~1 s), which `import motioncraft.motion` should not pay
    from motioncraft.geometry.rotations import slerp_axis_angle

    out[..., rot] = slerp_axis_angle(r0, r1, w[:, None]).flatten(-2)

    out = out.to(device=data.device, dtype=data.dtype)
    exact = (w == 0)[:, None].to(data.device)
    return torch.where(exact, data.index_select(-2, i0.to(data.device)), out)


def _as_fps(name: str, value: float) -> float:
    try:
        fps = float(value)
    except (TypeError, ValueError):
        fps = math.nan
    if isinstance(value, bool) or not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return fps
