"""The condition encoder of the trajectory modality.

``(B, T, FEATURE_DIM)`` features -> ``(B, F, out_dim)`` motion-rate states:

a small temporal convolution stack (a stem, then residual pre-norm blocks of LayerNorm, GELU and a dilated
convolution with dilations 1, 2, 4, ...), resampled to the motion rate and projected to ``out_dim``.
The core builds it as ``Encoder(feature_dim=..., out_dim=..., feature_rate=..., motion_fps=...)`` plus the
recipe's ``encoder:`` options, and calls ``set_feature_stats(mean, std)`` with the training set's statistics.

Padded feature frames (``mask`` False) are zeroed before every convolution and normalisation is per frame,
so padding never leaks into the states. Motion frame ``f`` (at ``f / motion_fps`` s) reads the features at
position ``f * feature_rate / motion_fps`` (linear interpolation; features faster than the motion are first
averaged over about one motion frame). Without ``num_frames`` the output has
``F = round(T * motion_fps / feature_rate)`` frames; with it, exactly ``num_frames``, zero where the features
ran out.
"""

from __future__ import annotations

import math

import torch
from motioncraft.errors import ConfigError
from torch import nn
from torch.nn import functional as F

from motioncraft_trajectory.spec import FEATURE_DIM, FEATURE_RATE


class TrajectoryEncoder(nn.Module):
    """Encode ``(B, T, feature_dim)`` features into ``(B, F, out_dim)`` motion-rate states."""

    def __init__(
        self,
        feature_dim: int = FEATURE_DIM,
        out_dim: int = 128,
        feature_rate: float = FEATURE_RATE,
        motion_fps: float = 30.0,
        *,
        hidden_dim: int = 64,
        num_layers: int = 2,
        kernel_size: int = 5,
        dropout: float = 0.0,
    ):
        super().__init__()
        for name, value in (("feature_dim", feature_dim), ("out_dim", out_dim), ("hidden_dim", hidden_dim)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"{name} must be a positive integer, got {value!r}")
        if not feature_rate > 0 or not motion_fps > 0:
            raise ConfigError(f"feature_rate and motion_fps must be positive, got {feature_rate} and {motion_fps}")
        if kernel_size < 1 or kernel_size % 2 == 0:
            raise ConfigError(f"kernel_size must be a positive odd integer, got {kernel_size!r}")
        self.feature_dim, self.out_dim = feature_dim, out_dim
        self.feature_rate, self.motion_fps = float(feature_rate), float(motion_fps)
        self.register_buffer("feature_mean", torch.zeros(feature_dim))
        self.register_buffer("feature_std", torch.ones(feature_dim))
        self.stem = nn.Conv1d(feature_dim, hidden_dim, kernel_size, padding=kernel_size // 2)
        self.blocks = nn.ModuleList(_Block(hidden_dim, kernel_size, 2**i, dropout) for i in range(num_layers))
        self.norm = nn.LayerNorm(hidden_dim)
        self.proj = nn.Linear(hidden_dim, out_dim)

    @torch.no_grad()
    def set_feature_stats(self, mean: torch.Tensor, std: torch.Tensor) -> None:
        """Normalise inputs with per-channel dataset statistics (kept in the state dict)."""
        self.feature_mean.copy_(torch.as_tensor(mean, dtype=self.feature_mean.dtype))
        self.feature_std.copy_(torch.as_tensor(std, dtype=self.feature_std.dtype).clamp_min(1e-6))

    def forward(
        self, features: torch.Tensor, mask: torch.Tensor | None = None, num_frames: int | None = None
    ) -> torch.Tensor:
        """``features`` (B, T, feature_dim), optional valid ``mask`` (B, T) -> (B, F, out_dim)."""
        if features.ndim != 3 or features.shape[-1] != self.feature_dim or features.shape[1] < 1:
            raise ValueError(f"expected features of shape (B, T >= 1, {self.feature_dim}), got {tuple(features.shape)}")
        if mask is not None and mask.shape != features.shape[:2]:
            raise ValueError(f"mask must have shape {tuple(features.shape[:2])}, got {tuple(mask.shape)}")
        valid = (features.new_ones(features.shape[:2]) if mask is None else mask.to(features.dtype)).unsqueeze(1)
        x = ((features - self.feature_mean) / self.feature_std).transpose(1, 2) * valid
        h = self.stem(x) * valid
        for block in self.blocks:
            h = block(h, valid)
        ratio = self.feature_rate / self.motion_fps
        frames = max(1, math.floor(features.shape[1] / ratio + 0.5)) if num_frames is None else num_frames
        h, motion_valid = to_motion_rate(h, valid, ratio, frames)
        out = self.proj(F.gelu(self.norm(h.transpose(1, 2))))
        return out * motion_valid.unsqueeze(-1).to(out.dtype)


def to_motion_rate(
    h: torch.Tensor, valid: torch.Tensor, ratio: float, num_frames: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """States ``(B, C, T)`` with validity ``(B, 1, T)`` -> ``(B, C, num_frames)`` and validity ``(B, num_frames)``.

    ``ratio = feature_rate / motion_fps``; a motion frame is valid when mostly covered by valid features.
    """
    length = h.shape[-1]
    h = h * valid
    if ratio > 1.0:  # average over about one motion frame first (anti-aliasing), masked frames excluded
        width = 2 * math.floor(ratio / 2) + 1
        h = F.avg_pool1d(h, width, stride=1, padding=width // 2)
        valid = F.avg_pool1d(valid, width, stride=1, padding=width // 2)
    # positions in float64 on the CPU (exact for long recordings; some accelerators have no float64)
    position = torch.arange(num_frames, dtype=torch.float64) * ratio
    lower = position.floor().long().clamp(max=length - 1)
    upper = (lower + 1).clamp(max=length - 1)
    frac = (position - lower).clamp(0.0, 1.0).to(device=h.device, dtype=h.dtype)
    lower, upper = lower.to(h.device), upper.to(h.device)
    weight = valid[..., lower] * (1 - frac) + valid[..., upper] * frac
    value = h[..., lower] * (1 - frac) + h[..., upper] * frac
    inside = (position <= length - 0.5).to(h.device)  # past the last feature frame's half-period: no condition
    motion_valid = (weight[:, 0] >= 0.5) & inside
    return value / weight.clamp_min(1e-6) * motion_valid.unsqueeze(1), motion_valid


class _Block(nn.Module):
    """``x + conv(dropout(gelu(norm(x))))`` with padded frames kept at zero; the norm is per frame."""

    def __init__(self, channels: int, kernel_size: int, dilation: int, dropout: float):
        super().__init__()
        self.norm = nn.LayerNorm(channels)
        self.conv = nn.Conv1d(channels, channels, kernel_size, padding=dilation * (kernel_size // 2), dilation=dilation)
        self.dropout = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
        y = F.gelu(self.norm(x.transpose(1, 2))).transpose(1, 2)
        return (x + self.conv(self.dropout(y) * valid)) * valid
