"""The trajectory condition encoder: a window's path -> motion-rate condition states for the control branch.

The path ``(x, z, sin yaw, cos yaw)`` is first re-expressed in the window's own frame
(:func:`motioncraft_trajectory.path.window_frame`: its first frame at the origin facing +Z), the canonical frame
the backbone generates each window in, so the branch sees "2 m ahead, then left" and never where in the world
the window happened to be. Positions are divided by :data:`PATH_SCALE`; the rest is the core's temporal
convolution stack (:class:`motioncraft.nn.TemporalConvEncoder`: a 5-tap stem, residual pre-norm blocks of
GroupNorm, GELU and dilated convolutions), which sees +-16 frames with the default three blocks.

Dataset statistics (``set_feature_stats``) are not applied: they describe world positions, which the window
frame removes; the scale is fixed instead (metres, unit headings).
"""

from __future__ import annotations

import torch
from torch import nn

from motioncraft.nn import TemporalConvEncoder
from motioncraft_trajectory.path import window_frame
from motioncraft_trajectory.spec import FEATURE_DIM, FEATURE_RATE

#: metres per unit of the encoder's position inputs (a 4 s window of walking covers a few metres)
PATH_SCALE = 2.0


class TrajectoryEncoder(TemporalConvEncoder):
    """Encode ``(B, T, 4)`` paths into ``(B, F, out_dim)`` motion-rate states (see the module docstring).

    Arguments as for :class:`~motioncraft.nn.TemporalConvEncoder`.
    """

    def __init__(
        self,
        feature_dim: int = FEATURE_DIM,
        out_dim: int = 128,
        feature_rate: float = FEATURE_RATE,
        motion_fps: float = 30.0,
        *,
        hidden_dim: int = 64,
        num_layers: int = 3,
        kernel_size: int = 5,
        groups: int = 8,
        dropout: float = 0.0,
    ):
        super().__init__(
            feature_dim,
            out_dim,
            feature_rate,
            motion_fps,
            hidden_dim=hidden_dim,
            num_layers=num_layers,
            kernel_size=kernel_size,
            groups=groups,
            dropout=dropout,
        )

    def build_input(self, feature_dim: int, hidden_dim: int, kernel_size: int) -> None:
        self.stem = nn.Conv1d(feature_dim, hidden_dim, kernel_size, padding=kernel_size // 2)

    def embed(self, x: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
        return self.stem(x.transpose(1, 2) * valid) * valid

    @torch.no_grad()
    def set_feature_stats(self, mean: torch.Tensor, std: torch.Tensor) -> None:
        """Accepted and not applied (see the module docstring); the shapes are checked."""
        for name, value in (("mean", mean), ("std", std)):
            if torch.as_tensor(value).shape != (self.feature_dim,):
                raise ValueError(f"feature {name} must have shape ({self.feature_dim},), got {tuple(value.shape)}")

    def forward(
        self, features: torch.Tensor, mask: torch.Tensor | None = None, num_frames: int | None = None
    ) -> torch.Tensor:
        """``features`` (B, T, 4) world paths and optional valid ``mask`` (B, T) -> (B, F, out_dim)."""
        if features.ndim == 3 and features.shape[-1] == self.feature_dim and features.shape[1] >= 1:
            local = window_frame(features)
            features = torch.cat([local[..., :2] / PATH_SCALE, local[..., 2:]], dim=-1)
        return super().forward(features, mask, num_frames)
