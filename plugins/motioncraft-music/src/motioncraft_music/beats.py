"""The music beats the core's Beat Alignment Score compares dance with (the spec's ``beats_ref``)."""

from __future__ import annotations

import numpy as np

from motioncraft_music.features import BEAT


def feature_beats(features: np.ndarray, feature_rate: float) -> np.ndarray:
    """Beat times (s): the frames of the beat one-hot channel of ``(T, 35)`` music features (AIST++'s beats)."""
    frames = np.flatnonzero(np.asarray(features)[:, BEAT] > 0.5)
    return frames.astype(np.float64) / feature_rate
