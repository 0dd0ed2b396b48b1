"""The music condition encoder: 35-dim music features -> motion-rate condition states for the control branch.

A per-frame linear projection of the features (onset envelope, MFCC, chroma, onset and beat one-hots),
followed by the core's small residual stack of pre-norm blocks (GroupNorm, GELU, dilated 3-tap convolution,
dilations 1, 2, 4, 8, ...; :class:`motioncraft.nn.TemporalConvEncoder`). A projection alone sees one frame:
it cannot tell an onset on the beat from one between beats, or how far the next beat is. The stack gives
every output frame +-15 frames (0.5 s, about one beat either side at 120 BPM) of rhythmic context, which is
what the dance's phrasing locks onto, while staying tiny (about 0.22 M parameters with the defaults).

The features have very different scales (MFCC 0 is in the hundreds, chroma in [0, 1]): call
:meth:`MusicEncoder.set_feature_stats` with the training set's per-column mean and std (kept in the
state dict); until then inputs pass unscaled and the GroupNorm layers absorb the scale.

Padding, locality and the alignment of feature frames to motion frames are those of
:mod:`motioncraft.nn.temporal`.
"""

from __future__ import annotations

import torch
from torch import nn

from motioncraft.nn import TemporalConvEncoder


class MusicEncoder(TemporalConvEncoder):
    """Encode ``(B, T, feature_dim)`` music features into ``(B, F, out_dim)`` motion-rate states.

    Arguments as for :class:`~motioncraft.nn.TemporalConvEncoder`; ``feature_dim`` is 35 for
    ``motioncraft_music.features``.
    """

    def __init__(
        self,
        feature_dim: int = 35,
        out_dim: int = 128,
        feature_rate: float = 30.0,
        motion_fps: float = 30.0,
        *,
        hidden_dim: int = 128,
        num_layers: int = 4,
        kernel_size: int = 3,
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
        self.inp = nn.Linear(feature_dim, hidden_dim)

    def embed(self, x: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
        return self.inp(x).transpose(1, 2) * valid
