"""The speech beats the core's Beat Alignment Score compares gestures with (the spec's ``beats_ref``)."""

from __future__ import annotations

import librosa
import numpy as np

from motioncraft_speech.features import ONSET

#: any hop works: librosa's frame units become feature frames with ``sr = HOP * feature_rate``
_HOP = 512


def feature_beats(features: np.ndarray, feature_rate: float) -> np.ndarray:
    """Beat times (s): the onsets librosa's peak picker finds in the onset-strength channel of ``(T, 2)`` features."""
    envelope = np.asarray(features, dtype=np.float64)[:, ONSET]
    if envelope.size < 3 or not np.any(envelope > 0):
        return np.zeros(0)
    frames = librosa.onset.onset_detect(onset_envelope=envelope, sr=round(_HOP * feature_rate), hop_length=_HOP)
    return np.asarray(frames, dtype=np.float64) / feature_rate
