"""Loading every kind of audio file users have, resampling, streaming, and every bad input."""

from __future__ import annotations

import hashlib
import os
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from motioncraft.audio import (
    MIN_SECONDS,
    SILENCE_PEAK,
    audio_duration,
    audio_info,
    audio_sha256,
    iter_audio,
    iter_frame_chunks,
    load_audio,
)
from motioncraft.errors import ConfigError, InputFileError

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
HAS_MP3 = "MP3" in sf.available_formats()


def tone(freq: float, sr: int, seconds: float, amp: float = 0.5) -> np.ndarray:
    t = np.arange(int(round(sr * seconds))) / sr
    return (amp * np.sin(2 * np.pi * freq * t)).astype(np.float32)


def peak_hz(x: np.ndarray, sr: int) -> float:
    spectrum = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    return float(np.fft.rfftfreq(len(x), 1 / sr)[np.argmax(spectrum)])


def write(path: Path, x: np.ndarray, sr: int, **kwargs: str) -> Path:
    sf.write(path, x, sr, **kwargs)
    return path


# -- formats ----------------------------------------------------------------------------------

FORMATS = [
    ("pcm16.wav", {"subtype": "PCM_16"}),
    ("float32.wav", {"subtype": "FLOAT"}),
    ("u8.wav", {"subtype": "PCM_U8"}),
    ("x.flac", {}),
    ("x.ogg", {"subtype": "VORBIS"}),
]
if HAS_MP3:
    FORMATS += [("x.mp3", {"format": "MP3"}), ("mp3_inside.wav", {"format": "MP3"})]


@pytest.mark.parametrize(("name", "kwargs"), FORMATS, ids=[f[0] for f in FORMATS])
def test_reads_every_format_with_correct_length_and_content(tmp_path: Path, name: str, kwargs: dict) -> None:
    path = write(tmp_path / name, tone(440, 22050, 1.5), 22050, **kwargs)
    y, sr = load_audio(path)
    assert sr == 16000 and y.dtype == np.float32 and y.ndim == 1
    assert abs(len(y) - 1.5 * 16000) <= 0.06 * 16000  # lossy codecs add priming samples
    assert abs(peak_hz(y, sr) - 440) < 3
    assert 0.4 < np.abs(y).max() < 0.6


def test_mp3_inside_a_wav_name_is_detected_by_content(tmp_path: Path) -> None:
    if not HAS_MP3:
        pytest.skip("this libsndfile cannot write MP3")
    path = write(tmp_path / "speech.wav", tone(300, 44100, 1.0), 44100, format="MP3")
    assert audio_info(path).format == "MP3"
    assert abs(audio_duration(path) - 1.0) < 0.06


def test_48k_stereo_is_downmixed_by_mean_and_resampled(tmp_path: Path) -> None:
    left = tone(440, 48000, 1.0)
    path = write(tmp_path / "stereo.wav", np.stack([left, np.zeros_like(left)], axis=1), 48000, subtype="FLOAT")
    y, sr = load_audio(path, target_sr=16000)
    assert len(y) == 16000 and abs(np.abs(y).max() - 0.25) < 0.01
    both, _ = load_audio(path, mono=False)
    assert both.shape == (16000, 2) and np.abs(both[:, 1]).max() < 1e-3


def test_resampling_keeps_the_frequency_of_a_1khz_sine() -> None:
    y, sr = load_audio(tone(1000, 44100, 2.0), sample_rate=44100, target_sr=16000)
    assert sr == 16000 and len(y) == 32000
    assert abs(peak_hz(y, sr) - 1000) < 1.0


def test_resampling_is_anti_aliased() -> None:
    # 10 kHz is above the 8 kHz Nyquist of 16 kHz: it must be filtered out, not folded to 6 kHz.
    mix = tone(1000, 44100, 1.0, 0.3) + tone(10000, 44100, 1.0, 0.3)
    y, sr = load_audio(mix, sample_rate=44100, target_sr=16000)
    spectrum = np.abs(np.fft.rfft(y * np.hanning(len(y))))
    freqs = np.fft.rfftfreq(len(y), 1 / sr)
    alias = spectrum[np.abs(freqs - 6000) < 50].max()
    assert alias < 1e-3 * spectrum[np.abs(freqs - 1000) < 50].max()


def test_streamed_blocks_equal_one_shot_load_and_stay_small(tmp_path: Path) -> None:
    path = write(tmp_path / "long.wav", tone(220, 44100, 7.0), 44100)
    whole, _ = load_audio(path)
    blocks = list(iter_audio(path, block_seconds=2.0))
    assert max(len(b) for b in blocks) <= 2.0 * 16000 + 64
    np.testing.assert_array_equal(np.concatenate(blocks), whole)


def test_reading_memory_is_bounded_by_the_output_not_the_file(tmp_path: Path) -> None:
    # 60 s of 48 kHz stereo: 23 MB as float32 in memory; the 16 kHz mono result is 3.8 MB.
    x = np.tile(tone(440, 48000, 1.0)[:, None], (60, 2))
    path = write(tmp_path / "big.wav", x, 48000)
    del x
    tracemalloc.start()
    try:
        y, _ = load_audio(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert len(y) == 60 * 16000
    assert peak < 9e6  # output 3.8 MB + one 5 s block (1.9 MB) and its downmix and resampling


def test_arrays_in_every_layout_and_integer_pcm() -> None:
    x = tone(440, 16000, 0.5)
    ref, _ = load_audio(x, sample_rate=16000)
    np.testing.assert_allclose(ref, x)
    stereo = np.stack([x, x], axis=1)
    np.testing.assert_allclose(load_audio(stereo, sample_rate=16000)[0], x)  # (N, C)
    np.testing.assert_allclose(load_audio(stereo.T, sample_rate=16000)[0], x)  # (C, N)
    pcm = (x * 32767).astype(np.int16)
    np.testing.assert_allclose(load_audio(pcm, sample_rate=16000)[0], x, atol=1e-4)
    u8 = np.round(x * 127 + 128).astype(np.uint8)
    np.testing.assert_allclose(load_audio(u8, sample_rate=16000)[0], x, atol=1e-2)


def test_array_problems() -> None:
    x = tone(440, 16000, 0.5)
    with pytest.raises(ConfigError, match="sample_rate"):
        load_audio(x)
    with pytest.raises(ConfigError, match="sample_rate"):
        load_audio(x, sample_rate=0)
    with pytest.raises(InputFileError, match="1-D or 2-D"):
        load_audio(x.reshape(2, 2, -1), sample_rate=16000)
    with pytest.raises(InputFileError, match="at most"):
        load_audio(np.zeros((100, 100), np.float32), sample_rate=16000)
    with pytest.raises(InputFileError, match="dtype"):
        load_audio(x > 0, sample_rate=16000)
    with pytest.raises(ConfigError, match="file path or a numpy array"):
        load_audio([0.1, 0.2], sample_rate=16000)  # type: ignore[arg-type]


def test_file_sample_rate_must_match_its_header(tmp_path: Path) -> None:
    path = write(tmp_path / "a.wav", tone(440, 22050, 0.5), 22050)
    assert len(load_audio(path, sample_rate=22050)[0]) == 8000
    with pytest.raises(ConfigError, match="22050 Hz"):
        load_audio(path, sample_rate=16000)


def test_header_duration_and_sha256(tmp_path: Path) -> None:
    path = write(tmp_path / "a.flac", tone(440, 32000, 2.5), 32000)
    info = audio_info(path)
    assert (info.sample_rate, info.channels, info.frames, info.format) == (32000, 1, 80000, "FLAC")
    assert audio_duration(path) == 2.5
    assert audio_sha256(path) == hashlib.sha256(path.read_bytes()).hexdigest()


def test_frame_chunks_are_aligned_and_cover_every_frame() -> None:
    sr, hop, context = 1000, 10, 3
    ramp = (np.arange(1234, dtype=np.float32) + 1) / 2000  # sample i holds (i + 1) / 2000
    chunks = list(iter_frame_chunks(ramp, sr, target_sr=sr, hop_length=hop, context_frames=context, chunk_frames=40))
    assert [c.start_frame for c in chunks] == [0, 40, 80, 120]
    assert sum(c.num_frames for c in chunks) == round(1234 / hop) == 123
    for c in chunks:
        assert len(c.samples) == (c.num_frames + 2 * context) * hop
        first = (c.start_frame - context) * hop  # absolute index of samples[0]
        idx = np.arange(first, first + len(c.samples))
        expected = np.where((idx >= 0) & (idx < len(ramp)), (idx + 1) / 2000, 0.0)
        np.testing.assert_allclose(c.samples, expected, rtol=1e-6)


# -- bad inputs -------------------------------------------------------------------------------


def test_missing_directory_and_empty(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match="does not exist") as err:
        load_audio(tmp_path / "nope.wav")
    assert err.value.path == tmp_path / "nope.wav"
    with pytest.raises(InputFileError, match="not a regular file"):
        load_audio(tmp_path)
    (tmp_path / "empty.wav").write_bytes(b"")
    with pytest.raises(InputFileError, match=r"empty \(0 bytes\)"):
        load_audio(tmp_path / "empty.wav")


def test_text_file_is_not_audio(tmp_path: Path) -> None:
    path = tmp_path / "notes.wav"
    path.write_text("this is a transcript, not audio\n" * 20)
    with pytest.raises(InputFileError, match="not an audio file in a format libsndfile or FFmpeg recognises") as err:
        load_audio(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(InputFileError, match="not an audio file"):
        audio_duration(path)


def test_truncated_wav_data(tmp_path: Path) -> None:
    data = write(tmp_path / "a.wav", tone(440, 16000, 1.0), 16000).read_bytes()
    (tmp_path / "cut.wav").write_bytes(data[: len(data) // 2])
    with pytest.raises(InputFileError, match="truncated"):
        load_audio(tmp_path / "cut.wav")
    (tmp_path / "header.wav").write_bytes(data[:20])
    with pytest.raises(InputFileError, match="corrupt or truncated"):
        load_audio(tmp_path / "header.wav")


@pytest.mark.parametrize("suffix", [".flac", ".ogg"])
def test_corrupt_compressed_files(tmp_path: Path, suffix: str) -> None:
    data = bytearray(write(tmp_path / f"a{suffix}", tone(440, 16000, 2.0), 16000).read_bytes())
    middle = len(data) // 2
    data[middle : middle + 1500] = np.random.default_rng(0).integers(0, 256, 1500, dtype=np.uint8).tobytes()
    (tmp_path / f"bad{suffix}").write_bytes(bytes(data))
    with pytest.raises(InputFileError, match="corrupt or truncated"):
        load_audio(tmp_path / f"bad{suffix}")


def test_truncated_mp3(tmp_path: Path) -> None:
    if not HAS_MP3:
        pytest.skip("this libsndfile cannot write MP3")
    data = write(tmp_path / "a.mp3", tone(440, 16000, 5.0), 16000, format="MP3").read_bytes()
    (tmp_path / "cut.mp3").write_bytes(data[: len(data) // 2])
    with pytest.raises(InputFileError, match="truncated"):
        load_audio(tmp_path / "cut.mp3")


def test_zero_samples(tmp_path: Path) -> None:
    path = write(tmp_path / "none.wav", np.zeros(0, np.float32), 16000)
    with pytest.raises(InputFileError, match="no audio samples"):
        load_audio(path)


@pytest.mark.parametrize("peak", [0.0, SILENCE_PEAK / 2])
def test_silent(tmp_path: Path, peak: float) -> None:
    x = np.full(16000, peak, np.float32)
    with pytest.raises(InputFileError, match="is silent"):
        load_audio(write(tmp_path / "quiet.wav", x, 16000, subtype="FLOAT"))
    quiet_but_real = tone(440, 16000, 1.0, amp=SILENCE_PEAK * 20)
    assert len(load_audio(quiet_but_real, sample_rate=16000)[0]) == 16000


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_nan_and_inf_samples(tmp_path: Path, bad: float) -> None:
    x = tone(440, 16000, 1.0)
    x[8000] = bad
    with pytest.raises(InputFileError, match=r"NaN or infinite samples \(first at 0.500 s\)"):
        load_audio(write(tmp_path / "nan.wav", x, 16000, subtype="FLOAT"))


def test_too_short_and_too_long(tmp_path: Path) -> None:
    short = write(tmp_path / "short.wav", tone(440, 16000, MIN_SECONDS / 2), 16000)
    with pytest.raises(InputFileError, match="too short"):
        load_audio(short)
    long_ = write(tmp_path / "long.flac", tone(440, 16000, 3.0), 16000)
    with pytest.raises(InputFileError, match="too long .* limit is 2 s"):
        next(iter_audio(long_, max_seconds=2.0))  # refused from the header, before decoding
    assert len(load_audio(long_, max_seconds=None)[0]) == 48000


def test_too_long_mp3_is_refused_while_decoding(tmp_path: Path) -> None:
    if not HAS_MP3:
        pytest.skip("this libsndfile cannot write MP3")
    path = write(tmp_path / "long.mp3", tone(440, 16000, 4.0), 16000, format="MP3")
    with pytest.raises(InputFileError, match="too long"):
        load_audio(path, max_seconds=2.0)


def test_unreadable_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = write(tmp_path / "locked.wav", tone(440, 16000, 0.5), 16000)
    if os.geteuid() == 0:  # root reads anything: simulate the kernel's refusal instead
        real_open = Path.open

        def refuse(self: Path, *args: object, **kwargs: object):  # type: ignore[no-untyped-def]
            if self == path:
                raise PermissionError(13, "Permission denied", str(self))
            return real_open(self, *args, **kwargs)

        monkeypatch.setattr(Path, "open", refuse)
    else:
        path.chmod(0)
    with pytest.raises(InputFileError, match="permission denied"):
        load_audio(path)


# -- phone, browser and video audio: FFmpeg through PyAV ---------------------------------------

MEDIA = ["m4a", "webm", "mp4", "mov"]


@pytest.mark.parametrize("suffix", MEDIA)
def test_phone_browser_and_video_audio_is_decoded_by_ffmpeg(tmp_path: Path, suffix: str, encode_media) -> None:
    source = write(tmp_path / "source.wav", np.stack([tone(440, 44100, 2.5), tone(440, 44100, 2.5)], axis=1), 44100)
    path = encode_media(source, tmp_path / f"clip.{suffix}")
    with pytest.raises(sf.LibsndfileError):
        sf.info(path)  # libsndfile refuses these containers: FFmpeg (PyAV) decodes them
    y, sr = load_audio(path, target_sr=16000)
    assert sr == 16000 and y.dtype == np.float32 and y.ndim == 1
    assert abs(len(y) / sr - 2.5) < 1 / 30  # the audio's length within one motion frame (encoder padding cut)
    assert abs(peak_hz(y, sr) - 440) < 3 and 0.4 < np.abs(y).max() < 0.6
    info = audio_info(path)
    assert info.format == suffix.upper() and info.subtype == {"webm": "OPUS"}.get(suffix, "AAC")
    assert info.channels == 2 and abs(info.duration - 2.5) < 0.05
    blocks = list(iter_audio(path, block_seconds=0.5))
    assert max(len(b) for b in blocks) <= 0.5 * 16000 + 2048 and abs(sum(map(len, blocks)) - len(y)) <= 1


def test_a_video_without_sound_is_one_clear_error(tmp_path: Path, encode_media) -> None:
    path = encode_media(None, tmp_path / "screen.mp4", audio=False)
    with pytest.raises(InputFileError, match="is a video without a sound track") as err:
        load_audio(path)
    assert err.value.path == path and "\n" not in str(err.value)


def test_truncated_m4a_is_refused(tmp_path: Path, encode_media) -> None:
    path = encode_media(write(tmp_path / "s.wav", tone(440, 44100, 3.0), 44100), tmp_path / "a.m4a")
    data = path.read_bytes()
    (tmp_path / "cut.m4a").write_bytes(data[: len(data) // 2])
    with pytest.raises(InputFileError, match="cut.m4a"):
        load_audio(tmp_path / "cut.m4a")


def test_without_pyav_the_error_says_what_to_install(tmp_path: Path, encode_media, monkeypatch) -> None:
    path = encode_media(write(tmp_path / "s.wav", tone(440, 44100, 1.0), 44100), tmp_path / "voice.m4a")
    monkeypatch.setitem(sys.modules, "av", None)  # as if PyAV were not installed
    with pytest.raises(InputFileError, match="pip install av") as err:
        load_audio(path)
    assert str(err.value).startswith(f"{path}: is not an audio file in a format libsndfile recognises")


# -- real files -------------------------------------------------------------------------------

REAL = [
    ("beat2/wave16k/2_scott_0_1_1.wav", "FLOAT", 16000, 1, 64.097),
    ("beat2/wave16k/2_scott_0_2_2.wav", "PCM_16", 16000, 1, 62.0),
    ("beat2/wave16k/2_scott_0_103_103_28s.wav", "MPEG_LAYER_III", 44100, 2, 28.68),
    ("audio/speech/198-209-0000.ogg", "VORBIS", 22050, 1, 13.91),
    ("audio/music/brahms_hungarian_dance_5.wav", "PCM_16", 22050, 1, 45.845),
]


@pytest.mark.parametrize(("rel", "subtype", "rate", "channels", "seconds"), REAL, ids=[r[0] for r in REAL])
def test_real_files(rel: str, subtype: str, rate: int, channels: int, seconds: float) -> None:
    path = DATA / rel
    if not path.exists():
        pytest.skip(f"shared sample data not found at {path}")
    info = audio_info(path)
    assert (info.subtype, info.sample_rate, info.channels) == (subtype, rate, channels)
    y, sr = load_audio(path)
    assert sr == 16000 and np.isfinite(y).all()
    assert abs(len(y) / sr - seconds) < 0.01
    assert abs(audio_duration(path) - seconds) < 0.01
