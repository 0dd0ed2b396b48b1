"""The speech plugin passes the core's conformance suite (motioncraft.testing), from an array and a file."""

from __future__ import annotations

import numpy as np
import soundfile as sf

from motioncraft.testing import ConformanceSuite, check_features
from motioncraft_speech.spec import SPEC

SAMPLE_RATE = 16000


def syllables(seconds: float = 2.0, sr: int = SAMPLE_RATE) -> np.ndarray:
    """A voice-like test signal: a 150 Hz tone switched on and off four times a second."""
    t = np.arange(int(seconds * sr)) / sr
    return (0.3 * np.sin(2 * np.pi * 150 * t) * (np.sin(2 * np.pi * 4 * t) > 0)).astype(np.float32)


class TestSpeechConformance(ConformanceSuite):
    spec = SPEC
    sample_input = syllables()
    sample_rate = SAMPLE_RATE


def test_a_wav_file_gives_frames_for_its_duration(tmp_path):
    path = tmp_path / "talk.wav"
    sf.write(path, syllables(1.5), SAMPLE_RATE)
    assert check_features(SPEC, path).shape == (45, SPEC.feature_dim)
