"""Co-speech motion follows its audio: jaw and expression with the energy, beat strokes on stressed syllables."""

from __future__ import annotations

import librosa
import numpy as np

from motioncraft.data.synth.audio import SPEECH_SR
from motioncraft.data.synth.body import joint_positions
from motioncraft.data.synth.gestures import speaking_activity
from motioncraft.motion.layout import SLICES, joint_dims


def _rms_30fps(samples: np.ndarray, num_frames: int) -> np.ndarray:
    rms = librosa.feature.rms(y=samples, frame_length=1024, hop_length=SPEECH_SR // 30 + 1, center=True)[0]
    return np.interp(np.arange(num_frames) / 30.0, np.arange(len(rms)) * (SPEECH_SR // 30 + 1) / SPEECH_SR, rms)


def test_speech_sequences_are_valid(speech_seqs):
    for seq in speech_seqs:
        samples, rate = seq.audio
        assert rate == SPEECH_SR and np.isfinite(samples).all() and np.abs(samples).max() <= 1.0
        assert 10 * 30 <= len(seq.motion) <= 18 * 30
        assert abs(len(samples) / rate - len(seq.motion) / 30.0) < 1 / 30
        assert np.isfinite(seq.motion).all() and not seq.motion[:, SLICES["face_shape"]].any()
        assert seq.captions[0].startswith("A person is giving a speech, and the content is ")
        assert len(seq.captions[0].split()) > 15


def test_jaw_and_expression_follow_the_energy(speech_seqs):
    for seq in speech_seqs:
        energy = _rms_30fps(seq.audio[0], len(seq.motion))
        jaw = seq.motion[:, joint_dims(22)][:, 0]
        assert np.corrcoef(jaw, energy)[0, 1] > 0.5
        expr = seq.motion[:, SLICES["face_expr"]][:, 0]
        assert np.corrcoef(expr, energy)[0, 1] > 0.5
        assert jaw.max() - jaw.min() > 0.1


def test_beat_strokes_land_on_stressed_syllables(speech_seqs, bodies):
    for seq in speech_seqs:
        strokes = np.array(seq.meta["stroke_times"])
        stressed = np.array(seq.meta["stressed_onsets"])
        assert len(strokes) >= 5 and np.isin(strokes, stressed).all()
        wrists = {"left": [20], "right": [21]}.get(seq.meta["handedness"], [20, 21])
        elbows = [j - 2 for j in wrists]
        pos = joint_positions(seq.motion.astype(np.float64), bodies[seq.meta["body_shape"]])
        hand = pos[:, wrists, 1] - pos[:, elbows, 1]  # forearm elevation of the gesturing arm(s)
        # the hand dips at each stroke: lower at the stroke than 0.1 s before and after
        frames = np.round(strokes * 30).astype(int)
        frames = frames[(frames > 3) & (frames < len(pos) - 3)]
        dip = ((hand[frames] < hand[frames - 3]) & (hand[frames] < hand[frames + 3])).any(axis=1)
        assert dip.mean() > 0.7


def test_arms_gesture_while_speaking_and_rest_in_pauses():
    from motioncraft.data.synth.audio import frame_energy, speech_script, synth_speech
    from motioncraft.data.synth.gestures import SpeakerStyle, gesture_tracks

    rng = np.random.default_rng(8)
    script = speech_script(rng, 12.0)
    n = 360
    energy = frame_energy(synth_speech(script, rng), SPEECH_SR, n)
    tracks, _ = gesture_tracks(script, energy, SpeakerStyle("both", 1.0, 1.0), rng)
    active = speaking_activity(script, n)
    assert active.max() == 1.0 and active[0] < 0.01  # sequences start at rest
    elbow = tracks["l_elbow"]
    assert elbow[active > 0.99].mean() > elbow[active < 0.3].mean() + 0.4
