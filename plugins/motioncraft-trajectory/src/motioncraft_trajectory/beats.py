"""Beats of the trajectory signal (the spec's ``beats_ref``).

For the Beat Alignment Score, ``motioncraft eval --modality trajectory``
calls ``feature_beats(features, feature_rate)`` with one test window's ``(T, FEATURE_DIM)`` features and
expects sorted beat times in seconds. This example takes the clear peaks of how fast the signal changes:
replace it with what a beat means for your modality, or remove ``beats_ref`` and ``"beat_align"`` from the
spec when it has none.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import find_peaks


def feature_beats(features: np.ndarray, feature_rate: float) -> np.ndarray:
    """Beat times (s): peaks, at least a quarter second apart, of the frame-to-frame change of the features."""
    x = np.asarray(features, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] < 3:
        return np.zeros(0)
    change = np.linalg.norm(np.diff(x, axis=0), axis=1)
    prominence = float(change.std()) or None
    peaks, _ = find_peaks(change, prominence=prominence, distance=max(1, round(feature_rate / 4)))
    return (peaks + 1) / feature_rate
