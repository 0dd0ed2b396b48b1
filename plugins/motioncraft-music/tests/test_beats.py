"""The music beat reader the core's Beat Alignment Score uses (the spec's ``beats_ref``)."""

from __future__ import annotations

import numpy as np

from motioncraft_music.beats import feature_beats
from motioncraft_music.features import BEAT, FEATURE_DIM, ONSET_PEAK
from motioncraft_music.spec import SPEC


def test_beats_are_the_beat_channel_frames_in_seconds():
    features = np.zeros((20, FEATURE_DIM), np.float32)
    features[[3, 9], BEAT] = 1.0
    features[5, ONSET_PEAK] = 1.0  # an onset peak is not a beat
    assert feature_beats(features, 30.0).tolist() == [0.1, 0.3]
    assert feature_beats(features, 15.0).tolist() == [0.2, 0.6]
    assert feature_beats(features[:0], 30.0).size == 0


def test_the_spec_scores_the_paper_columns_with_this_reader():
    assert SPEC.metrics == ("fid_h", "fid_b", "diversity", "beat_align")
    assert SPEC.load_beat_reader() is feature_beats
    assert (SPEC.window, SPEC.stride, SPEC.task_name, SPEC.task_title) == (120, 30, "m2d", "Music-to-Dance")
