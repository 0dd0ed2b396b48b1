"""Temporal convolution encoders of condition features, and their frame alignment to the motion rate.

:class:`TemporalConvEncoder` is the skeleton the speech and music condition encoders share: an input layer
(the subclass's), a residual stack of pre-norm blocks (:class:`ResidualConv`: GroupNorm, GELU, dilated
convolution, dilations 1, 2, 4, 8, ...), a final norm and GELU, resampling to the motion rate
(:func:`align_to_motion`) and a linear projection to ``out_dim``. Inputs are normalised with per-column
dataset statistics set by :meth:`TemporalConvEncoder.set_feature_stats` (kept in the state dict).

GroupNorm normalises each frame over its channel groups, not over time (:class:`FrameGroupNorm`), and padded
frames are zeroed before every convolution, so a frame's state depends only on the features within its
receptive field: a clip gives the same states alone, padded in a batch, or inside a longer recording
(windowed or outpainted generation), away from the edges.

Frame alignment: feature frame ``t`` is at ``t / feature_rate`` s and motion frame ``f`` at
``f / motion_fps`` s. Without ``num_frames`` the output has ``F = floor(T * motion_fps / feature_rate
+ 1/2)`` frames (:func:`default_motion_frames`). Features faster than the motion are averaged over the
window of feature frames nearest to each motion frame; slower ones are interpolated linearly. With
``num_frames`` the output is cropped or zero-padded at the end to exactly that length; zero rows are also
returned for every motion frame without valid features (the paper's position mask M_c).
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

from motioncraft.errors import ConfigError


class TemporalConvEncoder(nn.Module):
    """Encode ``(B, T, feature_dim)`` features into ``(B, F, out_dim)`` motion-rate states (module docstring).

    A subclass gives the constructor defaults and the input layer: :meth:`build_input` registers it and
    :meth:`embed` applies it. The attributes ``blocks``, ``norm`` and ``proj`` and the buffers
    ``feature_mean`` / ``feature_std`` are created here, in that order around the input layer.

    Args:
        feature_dim: values per feature frame.
        out_dim: width of the returned states.
        feature_rate: feature frames per second.
        motion_fps: motion frames per second.
        hidden_dim: channels of the convolution stack (a multiple of ``groups``).
        num_layers: residual blocks; block ``i`` uses dilation ``2**i``.
        kernel_size: taps of every convolution (odd).
        groups: GroupNorm groups.
        dropout: dropout inside each residual block.
    """

    feature_mean: torch.Tensor
    feature_std: torch.Tensor

    def __init__(
        self,
        feature_dim: int,
        out_dim: int,
        feature_rate: float,
        motion_fps: float,
        *,
        hidden_dim: int,
        num_layers: int,
        kernel_size: int,
        groups: int,
        dropout: float,
    ):
        super().__init__()
        for name, value in (("feature_dim", feature_dim), ("out_dim", out_dim), ("num_layers", num_layers)):
            if not isinstance(value, int) or value < 1:
                raise ConfigError(f"{name} must be a positive integer, got {value!r}")
        for name, rate in (("feature_rate", feature_rate), ("motion_fps", motion_fps)):
            if not rate > 0:
                raise ConfigError(f"{name} must be a positive number of frames per second, got {rate!r}")
        if kernel_size < 1 or kernel_size % 2 == 0:
            raise ConfigError(f"kernel_size must be a positive odd integer, got {kernel_size!r}")
        if groups < 1 or hidden_dim < groups or hidden_dim % groups:
            raise ConfigError(f"hidden_dim ({hidden_dim}) must be a positive multiple of groups ({groups})")
        self.feature_dim, self.out_dim = feature_dim, out_dim
        self.feature_rate, self.motion_fps = float(feature_rate), float(motion_fps)
        self.register_buffer("feature_mean", torch.zeros(feature_dim))
        self.register_buffer("feature_std", torch.ones(feature_dim))
        self.build_input(feature_dim, hidden_dim, kernel_size)
        self.blocks = nn.ModuleList(
            ResidualConv(hidden_dim, kernel_size, 2**i, groups, dropout) for i in range(num_layers)
        )
        self.norm = FrameGroupNorm(groups, hidden_dim)
        self.proj = nn.Linear(hidden_dim, out_dim)

    def build_input(self, feature_dim: int, hidden_dim: int, kernel_size: int) -> None:
        """Register the input layer (``feature_dim`` -> ``hidden_dim`` channels) as an attribute."""
        raise NotImplementedError(f"{type(self).__name__} must define build_input()")

    def embed(self, x: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
        """Normalised features ``(B, T, feature_dim)`` and validity ``(B, 1, T)`` -> ``(B, hidden_dim, T)``,
        zero where invalid."""
        raise NotImplementedError(f"{type(self).__name__} must define embed()")

    @torch.no_grad()
    def set_feature_stats(self, mean: torch.Tensor, std: torch.Tensor) -> None:
        """Normalise inputs with per-column dataset statistics (stored in the state dict)."""
        self.feature_mean.copy_(torch.as_tensor(mean, dtype=self.feature_mean.dtype))
        self.feature_std.copy_(torch.as_tensor(std, dtype=self.feature_std.dtype).clamp_min(1e-6))

    def forward(
        self, features: torch.Tensor, mask: torch.Tensor | None = None, num_frames: int | None = None
    ) -> torch.Tensor:
        """``features`` (B, T, feature_dim) and optional valid ``mask`` (B, T) -> (B, F, out_dim)."""
        valid = check_encoder_inputs(type(self).__name__, self.feature_dim, features, mask, num_frames)
        h = self.embed((features - self.feature_mean) / self.feature_std, valid)
        for block in self.blocks:
            h = block(h, valid)
        h = F.gelu(self.norm(h)) * valid
        if num_frames is None:
            num_frames = default_motion_frames(features.shape[1], self.feature_rate, self.motion_fps)
        h, motion_valid = align_to_motion(h, valid[:, 0], self.feature_rate / self.motion_fps, num_frames)
        return self.proj(h.transpose(1, 2)) * motion_valid.unsqueeze(-1).to(h.dtype)


def align_to_motion(
    h: torch.Tensor, valid: torch.Tensor, ratio: float, num_frames: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Resample ``h`` (B, C, T) with validity (B, T) from feature to motion rate, ``ratio = feature/motion``.

    Returns ``(B, C, num_frames)`` and its validity ``(B, num_frames)``; see the module docstring.
    """
    length = h.shape[-1]
    if math.isclose(ratio, 1.0):
        keep = min(length, num_frames)
        out = F.pad(h[..., :keep], (0, num_frames - keep))
        return out, F.pad(valid[:, :keep], (0, num_frames - keep)) > 0
    # frame arithmetic in float64 on the CPU (exact for long recordings); only integer indices and float32
    # (or the input's) weights go to the device, which may have no float64 at all (Apple's MPS)
    if ratio > 1.0:
        # window f covers feature frames [ceil(f r - r/2), ceil((f + 1) r - r/2)): a partition centred on f r
        f = torch.arange(num_frames + 1, dtype=torch.float64)
        bounds = torch.ceil(f * ratio - ratio / 2).clamp(0, length).long()
        first, width = bounds[:-1], bounds[1:] - bounds[:-1]
        taps = torch.arange(max(int(width.max()), 1))
        index = (first[:, None] + taps).clamp(max=length - 1).to(h.device)  # (F, W): each window's frames
        in_window = (taps < width[:, None]).to(h.device)
        dtype = torch.promote_types(h.dtype, torch.float32)
        weight = valid.to(dtype)[:, index] * in_window  # (B, F, W)
        total = (h.to(dtype)[..., index] * weight.unsqueeze(1)).sum(-1)  # a direct sum per window, in order
        count = weight.sum(-1)
        return (total / count.clamp_min(1.0).unsqueeze(1)).to(h.dtype), count > 0.5
    position = torch.arange(num_frames, dtype=torch.float64) * ratio
    lower = position.floor().long().clamp(max=length - 1)
    upper = (lower + 1).clamp(max=length - 1)
    frac = (position - lower).clamp(0.0, 1.0).to(device=h.device, dtype=h.dtype)
    inside = (position <= length - 0.5).to(device=h.device, dtype=h.dtype)  # past the last frame's half-period
    lower, upper = lower.to(h.device), upper.to(h.device)
    weight = valid.to(h.dtype)
    w_lo, w_hi = weight[:, lower] * (1 - frac) * inside, weight[:, upper] * frac * inside
    norm = (w_lo + w_hi).unsqueeze(1)
    out = (h[..., lower] * w_lo.unsqueeze(1) + h[..., upper] * w_hi.unsqueeze(1)) / norm.clamp_min(1e-6)
    return out, norm[:, 0] > 1e-6


class FrameGroupNorm(nn.GroupNorm):
    """GroupNorm of each frame of ``(B, C, T)`` over its channel groups; statistics never mix frames."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        batch, channels, length = x.shape
        flat = x.transpose(1, 2).reshape(batch * length, channels)
        out = F.group_norm(flat, self.num_groups, self.weight, self.bias, self.eps)
        return out.reshape(batch, length, channels).transpose(1, 2)


class ResidualConv(nn.Module):
    """``x + conv(dropout(gelu(norm(x))))`` on ``(B, C, T)`` with padded frames kept at zero."""

    def __init__(self, channels: int, kernel_size: int, dilation: int, groups: int, dropout: float):
        super().__init__()
        self.norm = FrameGroupNorm(groups, channels)
        self.conv = nn.Conv1d(channels, channels, kernel_size, padding=dilation * (kernel_size // 2), dilation=dilation)
        self.dropout = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
        """``x`` (B, C, T) and validity ``valid`` (B, 1, T) -> (B, C, T)."""
        return (x + self.conv(self.dropout(F.gelu(self.norm(x))) * valid)) * valid


def check_encoder_inputs(
    name: str, feature_dim: int, features: torch.Tensor, mask: torch.Tensor | None, num_frames: int | None
) -> torch.Tensor:
    """Validate an encoder's forward arguments (``ValueError`` starting with ``name``); return the validity
    as a float ``(B, 1, T)`` tensor (all ones without ``mask``)."""
    if features.ndim != 3 or features.shape[-1] != feature_dim:
        raise ValueError(
            f"{name} expects features of shape (B, T, {feature_dim}), got {tuple(features.shape)}; "
            f"was it built for feature_dim={feature_dim}?"
        )
    if features.shape[1] < 1:
        raise ValueError(f"{name} needs at least one feature frame")
    if num_frames is not None and (isinstance(num_frames, bool) or not isinstance(num_frames, int) or num_frames < 1):
        raise ValueError(f"{name}: num_frames must be a positive integer, got {num_frames!r}")
    if mask is None:
        return features.new_ones(features.shape[0], 1, features.shape[1])
    if mask.shape != features.shape[:2]:
        raise ValueError(f"{name}: mask must have shape {tuple(features.shape[:2])}, got {tuple(mask.shape)}")
    return mask.to(features.dtype).unsqueeze(1)


def default_motion_frames(length: int, feature_rate: float, motion_fps: float) -> int:
    """Motion frames spanned by ``length`` feature frames: ``round(length * motion_fps / feature_rate)``, half up,
    at least 1."""
    return max(1, math.floor(length * motion_fps / feature_rate + 0.5))
