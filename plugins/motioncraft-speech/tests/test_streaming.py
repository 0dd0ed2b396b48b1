"""The incremental speech extractor against whole-file extraction, its look-ahead and its bounded memory."""

from __future__ import annotations

import numpy as np
import pytest

import motioncraft_speech.features as speech
from motioncraft.audio.analysis import analyze_in_chunks
from motioncraft.testing.numerics import assert_close_ulps
from motioncraft_speech.features import ENERGY, ONSET, extract_features
from motioncraft_speech.streaming import SpeechFeatureStream


def voice(sr: int, seconds: float) -> np.ndarray:
    """Syllable-gated harmonics over low noise: energy and onsets that change every frame or so."""
    t = np.arange(int(sr * seconds)) / sr
    tone = sum(np.sin(2 * np.pi * 150 * k * t) / k for k in range(1, 4))
    gate = np.clip(np.sin(2 * np.pi * 3.7 * t), 0, None)
    noise = 1e-3 * np.random.default_rng(0).standard_normal(len(t))
    return (0.3 * tone * gate + noise).astype(np.float32)


def stream(y: np.ndarray, sr: int, sizes: list[int], **kwargs) -> tuple[np.ndarray, SpeechFeatureStream]:
    extractor = SpeechFeatureStream(sr, **kwargs)
    out, i, k = [], 0, 0
    while i < len(y):
        n = sizes[k % len(sizes)]
        out.append(extractor.push(y[i : i + n]))
        i, k = i + n, k + 1
    out.append(extractor.finish())
    return np.concatenate(out), extractor


def loud_reference(y: np.ndarray, sr: int) -> float:
    """The whole file's loud-speech level (dBFS), as extract_features computes it."""
    energy, _ = analyze_in_chunks(
        y,
        sr,
        speech._frame_features,
        target_sr=speech.SAMPLE_RATE,
        hop_length=speech.HOP_LENGTH,
        context_frames=speech._CONTEXT_FRAMES,
    )
    return float(np.percentile(energy, speech._LOUD_PERCENTILE))


@pytest.mark.parametrize("sr", [16000, speech.SAMPLE_RATE])
def test_streamed_features_equal_whole_file_extraction_with_the_files_reference(sr: int) -> None:
    y = voice(sr, 5.0)
    whole = extract_features(y, sample_rate=sr)
    # chunk sizes that align with nothing (frames, resampler blocks, each other)
    streamed, _ = stream(y, sr, [777, 5003, 91, 16000], reference_db=loud_reference(y, sr))
    assert streamed.shape == whole.shape
    floor_db = -20 * np.log10(speech._ABS_FLOOR)
    assert_close_ulps(
        streamed, whole, ulps=16, scale=[floor_db / speech._ENERGY_UNIT_DB, floor_db / speech._ONSET_UNIT_DB]
    )


def test_without_a_reference_only_the_energy_offset_differs_and_vanishes_once_all_is_seen() -> None:
    sr = 16000
    y = voice(sr, 4.0)
    whole = extract_features(y, sample_rate=sr)
    streamed, _ = stream(y, sr, [4000])
    np.testing.assert_allclose(streamed[:, ONSET], whole[:, ONSET], atol=1e-5)
    offset = whole[:, ENERGY] - streamed[:, ENERGY]
    assert np.abs(offset[:30]).max() > 1e-3  # the first second is relative to a reference not yet settled
    np.testing.assert_allclose(offset[-3:], 0.0, atol=1e-5)  # the last frames: the reference of the whole


def test_a_frame_is_final_one_frame_after_its_centre_and_pending_covers_the_rest() -> None:
    sr = speech.SAMPLE_RATE
    extractor = SpeechFeatureStream(sr)
    hop = speech.HOP_LENGTH
    y = voice(sr, 2.0)
    assert len(extractor.push(y[: 10 * hop])) == 10  # frame 9 reaches sample 10 * hop: all ten are final
    assert len(extractor.pending()) == 0
    assert len(extractor.push(y[10 * hop : 20 * hop - 1])) == 9  # frame 19 misses one sample
    pending = extractor.pending()
    assert len(pending) == 1 and np.isfinite(pending).all()
    assert extractor.frames_done == 19


def test_memory_is_bounded_by_the_chunk_not_the_stream() -> None:
    sr = 16000
    extractor = SpeechFeatureStream(sr, loudness_seconds=2.0)
    y = voice(sr, 1.0)
    sizes = []
    for _ in range(40):
        extractor.push(y)
        sizes.append((extractor.buffered_samples, len(extractor._energies)))
    assert max(s[0] for s in sizes[5:]) < 3 * speech.HOP_LENGTH
    assert {s[1] for s in sizes[5:]} == {60}


def test_the_spec_names_this_streamer() -> None:
    from motioncraft_speech.spec import SPEC

    assert SPEC.load_streamer_class() is SpeechFeatureStream
