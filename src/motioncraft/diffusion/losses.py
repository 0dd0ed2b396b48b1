"""Auxiliary losses on a predicted ``x_0`` window, next to the masked MSE of :func:`~.schedule.x0_loss`.

The frame-difference and foot losses take the same masks as ``x0_loss`` — ``dim_mask`` ``(D,)``/``(B, D)``
(True = the dataset has this value) and ``frame_mask`` ``(B, F)`` (True = real frame) — and ignore whatever masked
entries hold.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

import torch
from torch import Tensor

from motioncraft.errors import ConfigError
from motioncraft.motion.layout import FRAME_DIM, SLICES, part


def velocity_loss(
    pred: Tensor,
    target: Tensor,
    dim_mask: Tensor | None = None,
    frame_mask: Tensor | None = None,
    weights: Tensor | None = None,
) -> Tensor:
    """MSE between the frame-to-frame differences of ``pred`` and ``target`` ``(B, F, D)`` (MDM's ``L_vel``).

    A per-frame error that is independent from frame to frame costs ``x0_loss`` little but shows as jitter;
    this term prices it directly. Only differences between two consecutive real frames count. ``weights``
    ``(D,)`` multiply each value's squared differences; the mean stays over the valid entries, so a weight on
    a few values adds to what they cost and leaves every other value priced as without weights.
    """
    return difference_loss(pred, target, 1, dim_mask, frame_mask, weights)


def acceleration_loss(
    pred: Tensor,
    target: Tensor,
    dim_mask: Tensor | None = None,
    frame_mask: Tensor | None = None,
    weights: Tensor | None = None,
) -> Tensor:
    """MSE between the second differences of ``pred`` and ``target`` ``(B, F, D)``, over three consecutive real
    frames; masks and ``weights`` as :func:`velocity_loss`.

    A difference of order ``k`` scales an error at frequency ``ω`` (radians per frame) by ``(2 sin(ω/2))^k``, so
    the second difference prices a frame-to-frame alternation 16x and a motion ten frames long (ω ≈ 0.63) 0.15x,
    where the first difference prices them 4x and 0.38x: this term falls on jitter and leaves the slow motion,
    which the text decides, to the x0 loss.
    """
    return difference_loss(pred, target, 2, dim_mask, frame_mask, weights)


def difference_loss(
    pred: Tensor,
    target: Tensor,
    order: int,
    dim_mask: Tensor | None = None,
    frame_mask: Tensor | None = None,
    weights: Tensor | None = None,
) -> Tensor:
    """MSE between the ``order``-th frame differences of ``pred`` and ``target`` ``(B, F, D)``; a difference
    counts where all the ``order + 1`` frames it spans are real."""
    if pred.shape != target.shape or pred.dim() != 3:
        raise ValueError(f"pred and target must both be (B, F, D), got {tuple(pred.shape)} and {tuple(target.shape)}")
    if isinstance(order, bool) or not isinstance(order, int) or order < 1:
        raise ValueError(f"order must be a positive integer, got {order!r}")
    batch, frames, dims = pred.shape
    if frames <= order:
        return pred.new_zeros(())
    valid = torch.ones(batch, frames - order, dims, dtype=torch.bool, device=pred.device)
    if dim_mask is not None:
        valid = valid & dim_mask.to(device=pred.device, dtype=torch.bool).reshape(
            -1 if dim_mask.dim() == 2 else 1, 1, dims
        )
    if frame_mask is not None:
        fm = frame_mask.to(device=pred.device, dtype=torch.bool)
        spans = fm[:, order:]
        for k in range(order):
            spans = spans & fm[:, k : frames - order + k]
        valid = valid & spans[..., None]
    diff = torch.diff(pred, n=order, dim=1) - torch.diff(target, n=order, dim=1)
    squared = torch.where(valid, diff, torch.zeros((), dtype=pred.dtype, device=pred.device)).square()
    if weights is not None:
        if weights.shape != (dims,):
            raise ValueError(f"weights must be ({dims},), got {tuple(weights.shape)}")
        squared = squared * weights.to(device=pred.device, dtype=pred.dtype)
    return squared.sum() / valid.sum().clamp(min=1).to(pred.dtype)


def foot_contact_loss(
    pred_feet: Tensor, real_contact: Tensor, frame_mask: Tensor | None = None, fps: float = 30.0
) -> Tensor:
    """Mean squared speed (m/s)² of the predicted contact joints where the real ones are in contact (MDM's
    ``L_foot``): ``pred_feet`` ``(B, F, J, 3)`` metres, ``real_contact`` ``(B, F, J)`` bool.

    A foot the data plants must not slide in the prediction; a gliding walk (the root moving, the planted feet
    moving with it) costs this term its walking speed squared, a stepping one nothing. The speed between
    frames ``f`` and ``f + 1`` counts where the real joint is in contact at ``f`` and both frames are real.
    """
    if pred_feet.dim() != 4 or real_contact.shape != pred_feet.shape[:3]:
        raise ValueError(
            f"expected feet (B, F, J, 3) and contacts (B, F, J), got {tuple(pred_feet.shape)} and "
            f"{tuple(real_contact.shape)}"
        )
    if pred_feet.shape[1] < 2:
        return pred_feet.new_zeros(())
    valid = real_contact[:, :-1].to(torch.bool)
    if frame_mask is not None:
        fm = frame_mask.to(device=pred_feet.device, dtype=torch.bool)
        valid = valid & (fm[:, 1:] & fm[:, :-1])[..., None]
    speed2 = (torch.diff(pred_feet, dim=1) * fps).square().sum(-1)
    squared = torch.where(valid, speed2, torch.zeros((), dtype=speed2.dtype, device=speed2.device))
    return squared.sum() / valid.sum().clamp(min=1).to(speed2.dtype)


#: stage 1's default ``velocity_loss_weights``: the root translation's frame-to-frame change weighs 10x. Its height
#: is normalised by its spread over sitting, squatting and jumping (10 cm), so a height that shakes by half a
#: centimetre every frame cost the unweighted velocity term almost nothing (benchmarks/RESULTS.md, "Why the walker
#: does not walk: the words, and the root that bobbed": 10x keeps R-Precision and FID and brings the root jitter
#: to the ground truth's; 100x smooths it below the ground truth's and costs FID).
DEFAULT_VELOCITY_LOSS_WEIGHTS: Mapping[str, float] = MappingProxyType({"trans": 10.0})


#: loss-weight names for parts of the root translation ``trans`` (x, height, z): its height, which keeps its
#: absolute value in the model space, and its ground-plane position (per-frame steps with ``root_encoding:
#: velocity``), so that the two can be priced apart
TRANS_PARTS: Mapping[str, tuple[int, ...]] = MappingProxyType(
    {"root_height": (SLICES["trans"].start + 1,), "root_ground": (SLICES["trans"].start, SLICES["trans"].start + 2)}
)


def value_weights(weights: Mapping[str, float] | None) -> Tensor | None:
    """A ``(322,)`` per-value loss weight from ``{name: weight}``; names are storage slices (``trans``,
    ``pose_hand``, ...), body parts (``left_arm``, ...) or :data:`TRANS_PARTS` (``root_height``,
    ``root_ground``); unnamed values weigh 1; a later name overrides an earlier one where they overlap.
    ``None``/empty -> None."""
    if not weights:
        return None
    out = torch.ones(FRAME_DIM)
    for name, w in weights.items():
        if not (isinstance(w, int | float) and w >= 0):
            raise ConfigError(f"loss weight of {name!r} must be a non-negative number, got {w!r}")
        if name in SLICES:
            out[SLICES[name]] = float(w)
        elif name in TRANS_PARTS:
            out[list(TRANS_PARTS[name])] = float(w)
        else:
            try:
                dims = list(part(name).dims)
            except (KeyError, ValueError):
                known = ", ".join([*SLICES, *TRANS_PARTS])
                raise ConfigError(f"unknown loss weight name {name!r}; use a slice ({known}) or a body part") from None
            out[dims] = float(w)
    return out


def scale_height_weight(weights: Tensor | None, scale: float) -> Tensor | None:
    """Per-value loss ``weights`` (``(322,)``, or ``None`` for all 1) with the root height's weight times ``scale``.

    A backbone trained with ``root_height_std`` normalises the height by a smaller spread than the measured one, so a
    centimetre of height is more normalised units; its loss terms are scaled by ``(root_height_std / measured)²``
    to price that centimetre as before (the exported bundle records the scale as ``training.height_loss_scale``).
    """
    if scale == 1.0:
        return weights
    out = torch.ones(FRAME_DIM) if weights is None else weights.clone()
    out[list(TRANS_PARTS["root_height"])] *= scale
    return out


def snr_weight_cap(cap: float | None) -> float | None:
    """``cap`` of :func:`snr_weights` checked: a number >= 1, or ``None`` (no weighting)."""
    if cap is not None and (isinstance(cap, bool) or not isinstance(cap, int | float) or cap < 1):
        raise ConfigError(f"snr_weight_max must be a number >= 1 or null, got {cap!r}")
    return None if cap is None else float(cap)


def snr_weights(alphas_cumprod: Tensor, t: Tensor, cap: float | None) -> Tensor | None:
    """Per-row x0-loss weights ``(B,)``: each row's signal-to-noise ratio ``ᾱ_t / (1 − ᾱ_t)`` clamped to ``[1, cap]``.

    The plain x0 MSE prices the small noise left in a low-``t`` row at almost nothing; eps-prediction weighs that
    row by its SNR. This weighting follows eps-prediction down to 1 at high noise (the truncated-SNR weighting of
    Salimans & Ho 2022), capped at ``cap`` as in Min-SNR (Hang et al. 2023). On the synthetic set it stills a
    speaker's root but costs the text task (benchmarks/RESULTS.md, "Where the speaker's bob comes from").
    ``cap=None``: no weighting (``None``).
    """
    cap = snr_weight_cap(cap)
    if cap is None:
        return None
    a = alphas_cumprod.to(t.device)[t]
    return (a / (1 - a)).clamp(1.0, cap).to(torch.float32)
