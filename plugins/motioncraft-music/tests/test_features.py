"""Music features: the 35-column layout at 30 fps, beats and tempo, chunking, real music files."""

from __future__ import annotations

from pathlib import Path

import librosa
import numpy as np
import pytest
import soundfile as sf

import motioncraft_music.features as music
from motioncraft.audio import load_audio
from motioncraft.errors import InputFileError
from motioncraft.testing.numerics import assert_close_ulps
from motioncraft_music.features import (
    BEAT,
    CHROMA,
    ENVELOPE,
    FEATURE_DIM,
    FEATURE_RATE,
    MFCC,
    ONSET_PEAK,
    analyze,
    beat_times,
    extract_features,
)

DATA = Path(__file__).resolve().parents[3] / ".." / "shared" / "data"
SR = 22050


def clicks(bpm: float, seconds: float, first: float = 0.25) -> np.ndarray:
    """A 2 kHz blip on every beat over low noise."""
    y = 1e-3 * np.random.default_rng(0).standard_normal(int(SR * seconds))
    blip = np.hanning(256) * np.sin(2 * np.pi * 2000 * np.arange(256) / SR)
    for t in np.arange(first, seconds - 0.1, 60.0 / bpm):
        i = int(round(t * SR))
        y[i : i + 256] += 0.8 * blip
    return y.astype(np.float32)


def test_layout_matches_the_spec() -> None:
    assert (FEATURE_DIM, FEATURE_RATE) == (35, 30.0)
    assert music.SAMPLE_RATE == 30 * 512 == music.HOP_LENGTH * FEATURE_RATE
    columns = [ENVELOPE, MFCC, CHROMA, slice(ONSET_PEAK, ONSET_PEAK + 1), slice(BEAT, BEAT + 1)]
    assert [c.stop - c.start for c in columns] == [1, 20, 12, 1, 1]
    assert np.concatenate([np.arange(35)[c] for c in columns]).tolist() == list(range(35))


def test_click_track_tempo_and_beats() -> None:
    y = clicks(120, 12.0)
    a = analyze(y, sample_rate=SR)
    assert a.features.shape == (360, 35) and a.features.dtype == np.float32
    assert a.tempo_bpm == pytest.approx(120, rel=0.03)
    clicks_at = np.arange(0.25, 11.9, 0.5)
    # every tracked beat sits on a click (within one frame)
    assert np.abs(a.beat_times[:, None] - clicks_at[None]).min(axis=1).max() <= 1 / 30 + 1e-9
    assert len(a.beat_frames) >= 18
    np.testing.assert_array_equal(np.flatnonzero(a.features[:, BEAT]), a.beat_frames)
    np.testing.assert_array_equal(np.flatnonzero(a.features[:, ONSET_PEAK]), a.onset_frames)
    np.testing.assert_allclose(beat_times(a.features), a.beat_times)
    np.testing.assert_allclose(beat_times(y, sample_rate=SR), a.beat_times)


def test_onset_envelope_peaks_on_the_onset_frame() -> None:
    y = 1e-3 * np.random.default_rng(1).standard_normal(SR * 4)
    start = int(2.0 * SR)
    y[start : start + SR // 3] += 0.5 * np.sin(2 * np.pi * 330 * np.arange(SR // 3) / SR)
    x = extract_features(y.astype(np.float32), sample_rate=SR)
    assert int(np.argmax(x[:, 0])) == 60
    assert x[:4, 0].tolist() == [0.0] * 4  # nothing measured against the padding before t = 0


def test_chunked_extraction_equals_whole_signal(monkeypatch: pytest.MonkeyPatch) -> None:
    t = np.arange(SR * 20) / SR
    chords = sum(np.sin(2 * np.pi * f * t) for f in (261.6, 329.6, 392.0)) * (0.5 + 0.5 * np.sin(2 * np.pi * 0.3 * t))
    y = (0.1 * chords).astype(np.float32) + clicks(100, 20.0)
    whole = extract_features(y, sample_rate=SR)
    monkeypatch.setattr(music, "_CHUNK_FRAMES", 150)  # 4 chunks instead of 1
    chunked = extract_features(y, sample_rate=SR)
    # The same frames, computed on other matrix sizes: BLAS and FFT kernels sum in a size- and CPU-dependent
    # order (AMD EPYC: MFCC values near 467 differ by 6e-5, 1 ULP), so each block is compared to a few float32
    # ULPs of the magnitude it is computed from. The log-mel spectrogram is floored at -100 dB; the envelope
    # is a mean of its differences (scale 100 dB); an MFCC is an orthonormal DCT of 128 such values, at most
    # sqrt(128) * 100 dB. Chroma CENS lies in [0, 1] but comes from a constant-Q transform whose float32 FFT
    # convolutions of up to 1.6 s filters accumulate rounding over ~15 stages: 128 ULPs at 1 (1.5e-5). A wrong
    # chunk boundary or context moves these by whole dB or tenths of chroma, orders of magnitude more.
    mel_db = 100.0
    assert_close_ulps(chunked[:, ENVELOPE], whole[:, ENVELOPE], ulps=8, scale=mel_db, msg="envelope")
    assert_close_ulps(chunked[:, MFCC], whole[:, MFCC], ulps=8, scale=np.sqrt(music.N_MELS) * mel_db, msg="mfcc")
    assert_close_ulps(chunked[:, CHROMA], whole[:, CHROMA], ulps=128, scale=1.0, msg="chroma")
    # onset peaks and beats are decisions on the envelope, which rounding could flip only at an exact tie
    np.testing.assert_array_equal(chunked[:, [ONSET_PEAK, BEAT]], whole[:, [ONSET_PEAK, BEAT]])


def test_bad_input_is_reported(tmp_path: Path) -> None:
    (tmp_path / "song.mp3").write_text("not music")
    with pytest.raises(InputFileError, match="not an audio file"):
        extract_features(tmp_path / "song.mp3")
    with pytest.raises(InputFileError, match="is silent"):
        extract_features(np.zeros(SR, np.float32), sample_rate=SR)


REAL = [
    "audio/music/brahms_hungarian_dance_5.wav",
    "audio/music/brahms_hungarian_dance_5.ogg",
    "audio/music/Kevin_MacLeod_-_Vibe_Ace.ogg",
    "audio/music/Karissa_Hobbs_-_Lets_Go_Fishin.ogg",
]


@pytest.mark.parametrize("rel", REAL)
def test_real_music(rel: str) -> None:
    path = DATA / rel
    if not path.exists():
        pytest.skip(f"shared sample data not found at {path}")
    a = analyze(path)
    x = a.features
    assert x.shape[1] == 35 and abs(x.shape[0] - sf.info(path).duration * 30) <= 1
    assert np.isfinite(x).all()
    assert set(np.unique(x[:, [ONSET_PEAK, BEAT]])) <= {0.0, 1.0}
    assert x[:, ENVELOPE].min() >= 0 and x[:, CHROMA].min() >= 0 and x[:, CHROMA].max() <= 1
    # beats are spaced at the tempo librosa estimates from the envelope
    librosa_bpm = librosa.feature.tempo(onset_envelope=x[:, 0].astype(np.float64), sr=music.SAMPLE_RATE)[0]
    assert a.tempo_bpm == pytest.approx(librosa_bpm)
    interval = np.median(np.diff(a.beat_times))
    assert interval == pytest.approx(60 / a.tempo_bpm, abs=1.5 / 30)
    # ...and agree with librosa's estimate from its own onset envelope within 10 %
    y, sr = load_audio(path, target_sr=music.SAMPLE_RATE)
    assert 60 / interval == pytest.approx(librosa.feature.tempo(y=y, sr=sr)[0], rel=0.1)
    assert len(a.beat_frames) > 0.8 * (x.shape[0] / 30) / interval
