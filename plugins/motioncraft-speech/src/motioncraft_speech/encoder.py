"""The speech condition encoder: prosody features -> motion-rate condition states for the control branch.

A temporal convolution stack (a 5-tap stem, then the core's residual pre-norm blocks of GroupNorm, GELU and
a dilated 5-tap convolution with dilations 1, 2, 4, 8, ...; :class:`motioncraft.nn.TemporalConvEncoder`):
with the default four blocks each output frame sees +-32 feature frames (about 2 s at 30 fps), the span of
a phrase's stress pattern that beat gestures follow. About 0.35 M parameters with the defaults.

Padding, locality and the alignment of feature frames to motion frames are those of
:mod:`motioncraft.nn.temporal`.
"""

from __future__ import annotations

import torch
from torch import nn

from motioncraft.nn import TemporalConvEncoder


class SpeechEncoder(TemporalConvEncoder):
    """Encode ``(B, T, feature_dim)`` speech features into ``(B, F, out_dim)`` motion-rate states.

    Arguments as for :class:`~motioncraft.nn.TemporalConvEncoder`; ``feature_dim`` is 2 for
    ``motioncraft_speech.features``.
    """

    def __init__(
        self,
        feature_dim: int = 2,
        out_dim: int = 128,
        feature_rate: float = 30.0,
        motion_fps: float = 30.0,
        *,
        hidden_dim: int = 128,
        num_layers: int = 4,
        kernel_size: int = 5,
        groups: int = 8,
        dropout: float = 0.1,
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
