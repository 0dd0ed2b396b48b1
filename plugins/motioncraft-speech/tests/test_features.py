"""Speech prosody features: shape and frame alignment, invariances, chunking, real BEAT2/LibriSpeech files."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

import motioncraft_speech.features as speech
from motioncraft.errors import InputFileError
from motioncraft.testing.numerics import assert_close_ulps
from motioncraft_speech.features import ENERGY, FEATURE_DIM, FEATURE_RATE, ONSET, extract_features

DATA = Path(__file__).resolve().parents[3] / ".." / "shared" / "data"


def burst(sr: int, seconds: float, start: float, length: float = 0.3, noise: float = 1e-3) -> np.ndarray:
    """Low noise with a 220 Hz tone from ``start`` to ``start + length`` seconds."""
    y = noise * np.random.default_rng(0).standard_normal(int(sr * seconds))
    i, n = int(round(start * sr)), int(round(length * sr))
    y[i : i + n] += 0.5 * np.sin(2 * np.pi * 220 * np.arange(n) / sr)
    return y.astype(np.float32)


def test_constants_match_the_spec() -> None:
    assert (FEATURE_DIM, FEATURE_RATE) == (2, 30.0)
    assert speech.SAMPLE_RATE == speech.HOP_LENGTH * FEATURE_RATE


@pytest.mark.parametrize("seconds", [0.1, 1.0, 2.51, 7.3])
def test_one_frame_per_motion_frame(seconds: float) -> None:
    x = extract_features(burst(16000, seconds, 0.0, length=seconds), sample_rate=16000)
    assert x.dtype == np.float32 and x.shape == (round(seconds * 30), 2)


@pytest.mark.parametrize("start", [1.0, 2.5, 3.2])
def test_onset_and_energy_land_on_the_frame_where_the_sound_starts(start: float) -> None:
    x = extract_features(burst(16000, 5.0, start), sample_rate=16000)
    frame = round(start * 30)
    assert int(np.argmax(x[:, ONSET])) == frame
    assert int(np.argmax(np.diff(x[:, ENERGY]))) + 1 == frame
    assert x[frame + 3, ENERGY] > x[frame - 3, ENERGY] + 2  # 40+ dB louder in the burst
    assert x[:2, ONSET].tolist() == [0.0, 0.0]  # no onset against the padding before t = 0


def test_gain_invariant_and_deterministic() -> None:
    y = burst(16000, 3.0, 1.0)
    a = extract_features(y, sample_rate=16000)
    np.testing.assert_array_equal(a, extract_features(y, sample_rate=16000))  # the same computation: bit-equal
    # gain shifts every dB value by the same constant, which the relative energy and the flux cancel: only the
    # rounding of values up to 100 dB and the -100 dBFS floor (below this noise) remain; 1e-3 is ~1000 ULPs
    np.testing.assert_allclose(extract_features(0.05 * y, sample_rate=16000), a, atol=1e-3)


def test_chunked_extraction_equals_whole_signal(monkeypatch: pytest.MonkeyPatch) -> None:
    y = burst(22050, 6.0, 1.3) + burst(22050, 6.0, 4.0, noise=0.0)
    whole = extract_features(y, sample_rate=22050)
    monkeypatch.setattr(speech, "_CHUNK_FRAMES", 37)
    chunked = extract_features(y, sample_rate=22050)
    # Same frames, but the float32 mel projection runs on 37-frame instead of whole-signal matrices, and BLAS
    # kernels sum in a size- and CPU-dependent order (AMD EPYC: 24/360 values 1 ULP apart). Both channels are
    # differences of float32 dB values no larger than the -100 dB floors, so rounding scales with 100 dB in
    # each channel's unit: 8 float32 ULPs of that (<= 1e-5), far below a wrong chunk boundary (>= 0.1).
    floor_db = -20 * np.log10(speech._ABS_FLOOR)
    assert_close_ulps(
        chunked, whole, ulps=8, scale=[floor_db / speech._ENERGY_UNIT_DB, floor_db / speech._ONSET_UNIT_DB]
    )


def test_memory_does_not_grow_with_length(tmp_path: Path) -> None:
    y = burst(16000, 60.0, 10.0, length=40.0)
    for minutes in (2, 4):
        sf.write(tmp_path / f"{minutes}.wav", np.tile(y, minutes), 16000)
    extract_features(tmp_path / "2.wav")  # warm librosa's caches
    peaks = []
    for minutes in (2, 4):
        tracemalloc.start()
        try:
            extract_features(tmp_path / f"{minutes}.wav")
            peaks.append(tracemalloc.get_traced_memory()[1])
        finally:
            tracemalloc.stop()
    # whole-signal processing would double; chunked processing adds only the (T, 2) result
    assert peaks[1] < 1.25 * peaks[0]


def test_bad_input_is_reported() -> None:
    with pytest.raises(InputFileError, match="is silent"):
        extract_features(np.zeros(16000, np.float32), sample_rate=16000)
    with pytest.raises(InputFileError, match="too short"):
        extract_features(np.ones(100, np.float32), sample_rate=16000)


REAL = [
    "beat2/wave16k/2_scott_0_1_1.wav",  # IEEE float32 WAV
    "beat2/wave16k/2_scott_0_2_2.wav",  # PCM16
    "beat2/wave16k/2_scott_0_103_103_28s.wav",  # MP3 data in a .wav name, 44.1 kHz stereo
    "audio/speech/198-209-0000.ogg",
    "audio/speech/3436-172162-0000_16k.wav",
]


@pytest.mark.parametrize("rel", REAL)
def test_real_speech(rel: str) -> None:
    path = DATA / rel
    if not path.exists():
        pytest.skip(f"shared sample data not found at {path}")
    duration = sf.info(path).duration
    x = extract_features(path)
    assert x.shape[1] == 2 and abs(x.shape[0] - duration * 30) <= 1
    assert np.isfinite(x).all()
    assert x[:, ENERGY].min() >= -4.0 and x[:, ENERGY].max() < 1.0
    assert np.percentile(x[:, ENERGY], 95) == pytest.approx(0.0, abs=1e-6)
    assert x[:, ONSET].min() >= 0.0 and 1.0 < x[:, ONSET].max() < 10.0
    assert 0.1 < np.mean(x[:, ONSET] > 0.5) < 0.5  # speech: onsets on a fraction of frames, not all or none


def test_ogg_and_wav_of_the_same_speech_agree() -> None:
    ogg, wav = DATA / "audio/speech/198-209-0000.ogg", DATA / "audio/speech/198-209-0000_16k.wav"
    if not (ogg.exists() and wav.exists()):
        pytest.skip(f"shared sample data not found at {ogg.parent}")
    a, b = extract_features(ogg), extract_features(wav)
    n = min(len(a), len(b))
    for column in (ENERGY, ONSET):
        assert np.corrcoef(a[:n, column], b[:n, column])[0, 1] > 0.95
