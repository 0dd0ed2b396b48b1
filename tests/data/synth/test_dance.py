"""Dances hit their moves on the music's beats, and each genre dances differently."""

from __future__ import annotations

import numpy as np
from scipy.signal import argrelextrema

from motioncraft.data.synth.audio import GENRES, MUSIC_SR
from motioncraft.data.synth.body import joint_positions
from motioncraft.data.synth.dance import MOVE_SETS, STYLES
from motioncraft.motion.layout import SLICES


def _kinematic_beats(frames: np.ndarray, skeleton) -> np.ndarray:
    """Local minima of the mean joint speed (world positions of the 22 body joints)."""
    pos = joint_positions(frames.astype(np.float64), skeleton)
    speed = np.linalg.norm(pos[2:] - pos[:-2], axis=-1).mean(axis=1)
    return argrelextrema(speed, np.less)[0] + 1


def test_music_sequences_are_valid(music_seqs):
    assert {s.meta["genre"] for s in music_seqs} == set(GENRES)
    for seq in music_seqs:
        samples, rate = seq.audio
        assert rate == MUSIC_SR and np.isfinite(samples).all() and np.abs(samples).max() <= 1.0
        assert 10 * 30 <= len(seq.motion) <= 18 * 30
        assert np.isfinite(seq.motion).all() and not seq.motion[:, SLICES["face_shape"]].any()
        genre, style, song = seq.meta["genre"], seq.meta["style"], seq.meta["song"]
        assert style in STYLES[genre]
        assert seq.captions == (
            f"A dancer is performing a {genre} dance in the {style} style to the rhythm of the {song} song.",
        )
        assert 80 <= seq.meta["bpm"] <= 160


def test_kinematic_beats_fall_on_music_beats(music_seqs, bodies):
    for seq in music_seqs:
        beats = np.array(seq.meta["beat_times"]) * 30
        kin = _kinematic_beats(seq.motion, bodies[seq.meta["body_shape"]])
        hit = np.array([np.abs(kin - b).min() <= 2 for b in beats])
        assert hit.mean() >= 0.85, f"{seq.meta['genre']}: {hit.mean():.2f} of beats have a kinematic beat"
        on_beat = np.array([np.abs(beats - k).min() <= 2 for k in kin])
        assert on_beat.mean() >= 0.8, f"{seq.meta['genre']}: {on_beat.mean():.2f} of kinematic beats are on beats"


def test_shifted_beats_do_not_match(music_seqs, bodies):
    """The alignment test above can fail: half a beat off, the same motion misses most beats."""
    seq = music_seqs[0]
    period = 60.0 / seq.meta["bpm"] * 30
    beats = np.array(seq.meta["beat_times"]) * 30 + period / 2
    kin = _kinematic_beats(seq.motion, bodies[seq.meta["body_shape"]])
    assert np.mean([np.abs(kin - b).min() <= 2 for b in beats]) < 0.5


def test_genres_have_their_own_moves(music_seqs):
    for seq in music_seqs:
        assert set(seq.meta["moves"]) <= set(MOVE_SETS[seq.meta["genre"]])
    sets = [frozenset(m) for m in MOVE_SETS.values()]
    assert len(set(sets)) == len(GENRES)
