"""The music plugin passes the core's conformance suite (motioncraft.testing), from an array and a file."""

from __future__ import annotations

import numpy as np
import soundfile as sf

from motioncraft.testing import ConformanceSuite, check_features
from motioncraft_music.spec import SPEC

SAMPLE_RATE = 22050


def clicks(seconds: float = 2.0, sr: int = SAMPLE_RATE, bpm: float = 120.0) -> np.ndarray:
    """A beat: decaying 440 Hz clicks at ``bpm`` over quiet noise."""
    t = np.arange(int(seconds * sr)) / sr
    phase = (t * bpm / 60.0) % 1.0
    noise = np.random.default_rng(0).standard_normal(t.shape) * 0.01
    return (0.5 * np.sin(2 * np.pi * 440 * t) * np.exp(-phase * 20) + noise).astype(np.float32)


class TestMusicConformance(ConformanceSuite):
    spec = SPEC
    sample_input = clicks()
    sample_rate = SAMPLE_RATE


def test_a_wav_file_gives_frames_for_its_duration(tmp_path):
    path = tmp_path / "song.wav"
    sf.write(path, clicks(1.5), SAMPLE_RATE)
    assert check_features(SPEC, path).shape == (45, SPEC.feature_dim)
