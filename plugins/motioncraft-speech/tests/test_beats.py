"""The speech beat reader the core's Beat Alignment Score uses (the spec's ``beats_ref``)."""

from __future__ import annotations

import numpy as np

from motioncraft_speech.beats import feature_beats
from motioncraft_speech.features import ENERGY, FEATURE_DIM, ONSET
from motioncraft_speech.spec import SPEC


def test_beats_are_the_onset_peaks_in_seconds():
    features = np.zeros((90, FEATURE_DIM), np.float32)
    features[:, ENERGY] = 5.0  # energy is not read
    features[[15, 45, 75], ONSET] = [2.0, 3.0, 2.5]
    beats = feature_beats(features, 30.0)
    assert np.allclose(beats, [0.5, 1.5, 2.5], atol=1 / 30 + 1e-9)
    assert np.allclose(feature_beats(features, 60.0), beats / 2)


def test_silence_and_tiny_windows_have_no_beats():
    assert feature_beats(np.zeros((90, FEATURE_DIM), np.float32), 30.0).size == 0
    assert feature_beats(np.ones((2, FEATURE_DIM), np.float32), 30.0).size == 0


def test_the_spec_scores_the_paper_columns_with_this_reader():
    assert SPEC.metrics == ("fid_h", "fid_b", "face_l2", "beat_align", "diversity")
    assert SPEC.load_beat_reader() is feature_beats
    assert (SPEC.window, SPEC.stride, SPEC.task_name, SPEC.task_title) == (64, 64, "s2g", "Speech-to-Gesture")
