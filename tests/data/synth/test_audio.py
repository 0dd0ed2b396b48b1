"""Synthetic speech and music: valid samples, speech-like rhythm, drums on the beats, determinism."""

from __future__ import annotations

import librosa
import numpy as np
import pytest

from motioncraft.data.synth.audio import (
    GENRES,
    GROOVES,
    MUSIC_SR,
    SPEECH_SR,
    frame_energy,
    music_score,
    speech_script,
    synth_music,
    synth_speech,
)


@pytest.fixture(scope="module")
def speech():
    rng = np.random.default_rng(11)
    script = speech_script(rng, 12.0)
    return script, synth_speech(script, rng)


def _valid(x: np.ndarray, n: int) -> None:
    assert x.dtype == np.float32 and x.shape == (n,)
    assert np.isfinite(x).all() and np.abs(x).max() <= 1.0 and np.abs(x).max() > 0.5


def test_speech_samples_are_valid(speech):
    script, x = speech
    _valid(x, int(round(12.0 * SPEECH_SR)))


def test_speech_has_syllable_rhythm_and_pauses(speech):
    script, x = speech
    spoken = (script.phrases[:, 1] - script.phrases[:, 0]).sum()
    assert 3.5 < len(script.onsets) / spoken < 6.5  # syllables a second while speaking
    assert len(script.phrases) >= 2 and script.stress.any() and not script.stress.all()
    energy = frame_energy(x, SPEECH_SR, 360)
    t = np.arange(360) / 30.0
    gaps = [(b + 0.08, a - 0.08) for (_, b), (a, _) in zip(script.phrases[:-1], script.phrases[1:], strict=True)]
    in_pause = np.zeros(360, dtype=bool)
    for lo, hi in gaps:
        in_pause |= (t > lo) & (t < hi)
    assert in_pause.any()
    assert energy[in_pause].mean() < 0.05 * np.percentile(energy, 90)
    # a syllable-rate envelope: most energy modulation between 2 and 8 Hz
    env = energy - energy.mean()
    spectrum = np.abs(np.fft.rfft(env)) ** 2
    freqs = np.fft.rfftfreq(len(env), 1 / 30.0)
    assert spectrum[(freqs > 2) & (freqs < 8)].sum() > spectrum[freqs > 8].sum()


def test_frame_energy_matches_librosa_rms(speech):
    _, x = speech
    ours = frame_energy(x, SPEECH_SR, 360)
    theirs = librosa.feature.rms(y=x, frame_length=534, hop_length=SPEECH_SR // 30, center=True)[0][:360]
    assert np.corrcoef(ours[: len(theirs)], theirs)[0, 1] > 0.95


def test_speech_is_deterministic():
    a = synth_speech(speech_script(np.random.default_rng(3), 5.0), np.random.default_rng(4))
    b = synth_speech(speech_script(np.random.default_rng(3), 5.0), np.random.default_rng(4))
    c = synth_speech(speech_script(np.random.default_rng(5), 5.0), np.random.default_rng(4))
    assert np.array_equal(a, b) and not np.array_equal(a, c)


@pytest.mark.parametrize("genre", GENRES)
def test_music_is_valid_with_drums_on_the_beats(genre):
    rng = np.random.default_rng(GENRES.index(genre))
    score = music_score(genre, rng, 10.0)
    x = synth_music(score, rng)
    _valid(x, int(round(10.0 * MUSIC_SR)))
    lo, hi = GROOVES[genre].bpm
    assert 80 <= lo <= score.bpm <= hi <= 160
    assert np.allclose(np.diff(score.beats), 60.0 / score.bpm)
    onset = librosa.onset.onset_strength(y=x, sr=MUSIC_SR, hop_length=512)
    frames = np.round(score.beats * 30).astype(int)
    frames = frames[frames < len(onset) - 2]
    near = np.maximum.reduce([onset[np.clip(frames + d, 0, len(onset) - 1)] for d in (-1, 0, 1, 2)])
    assert near.mean() > 2.0 * np.median(onset)


def test_genres_sound_different():
    rng = np.random.default_rng(0)
    tempi = {g: GROOVES[g].bpm for g in GENRES}
    assert len(set(tempi.values())) == len(GENRES)
    a = synth_music(music_score("house", rng, 4.0), np.random.default_rng(1))
    b = synth_music(music_score("folk", rng, 4.0), np.random.default_rng(1))
    assert not np.allclose(a[: len(b)], b[: len(a)])
