"""Encoding: MP4 duration/frames/audio stream, GIF frames and delays, audio fitting, atomic failure."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest

from motioncraft.errors import ConfigError, InputFileError, OutputExistsError
from motioncraft.render.video import encode_video, gif_fps, prepare_audio, probe_video, video_format_for

SIZE = (160, 90)


def _frames(n: int, size=SIZE):
    width, height = size
    for k in range(n):
        frame = np.full((height, width, 3), 20 * (k % 10), dtype=np.uint8)
        frame[:, : (k * 7) % width] = 255  # a moving edge
        yield frame


def test_mp4_has_the_right_frames_duration_and_size(tmp_path):
    path = encode_video(_frames(20), tmp_path / "v.mp4", fps=30, size=SIZE)
    info = probe_video(path)
    assert (info.num_frames, info.width, info.height, info.video_codec) == (20, 160, 90, "h264")
    assert info.seconds == pytest.approx(20 / 30, abs=1 / 30)
    assert not info.has_audio


def test_mp4_with_audio_has_an_aac_stream_of_the_video_length(tmp_path, tone):
    seconds = 20 / 30
    audio = prepare_audio(tone, seconds)
    path = encode_video(_frames(20), tmp_path / "a.mp4", fps=30, size=SIZE, audio=audio)
    info = probe_video(path)
    assert info.audio_codec == "aac"
    assert info.num_frames == 20
    assert info.seconds == pytest.approx(seconds, abs=1 / 30)


def test_prepare_audio_trims_and_pads_to_the_duration(tmp_path, tone):
    samples, rate = tone  # 2 s
    short = prepare_audio((samples, rate), 0.5, sample_rate=8000)
    long = prepare_audio((samples, rate), 3.0, sample_rate=8000)
    assert len(short) == 4000 and len(long) == 24000
    assert np.abs(long[:15000]).max() > 0.2
    assert np.abs(long[16100:]).max() == 0.0  # padded with silence after the 2 s of tone
    wav = tmp_path / "t.wav"
    import soundfile as sf

    sf.write(wav, samples, rate)
    assert len(prepare_audio(wav, 1.0)) == 44100


def test_bad_audio_names_the_file(tmp_path):
    bad = tmp_path / "speech.wav"
    bad.write_bytes(b"RIFF not really a wave file")
    with pytest.raises(InputFileError, match="speech.wav"):
        prepare_audio(bad, 1.0)
    with pytest.raises(InputFileError, match="missing.wav"):
        prepare_audio(tmp_path / "missing.wav", 1.0)


def test_gif_frame_count_and_delay(tmp_path):
    path = encode_video(_frames(12, (161, 91)), tmp_path / "v.gif", fps=25, size=(161, 91))  # odd sizes are fine
    frames = iio.imread(path, index=None)
    assert frames.shape[:3] == (12, 91, 161)
    assert iio.immeta(path, index=0)["duration"] == 40
    assert probe_video(path).num_frames == 12


def test_gif_fps_gives_whole_centisecond_delays():
    assert gif_fps(30) == 25
    assert gif_fps(25) == 25
    assert gif_fps(20) == 20
    assert gif_fps(60) == 50
    assert gif_fps(12) == pytest.approx(100 / 9)


class _Boom(RuntimeError):
    pass


def _failing(n_ok: int):
    yield from _frames(n_ok)
    raise _Boom("renderer crashed")


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_failure_mid_encode_leaves_nothing(tmp_path, suffix):
    out = tmp_path / f"v{suffix}"
    with pytest.raises(_Boom):  # the frame source's own error, not re-labelled as an encoder failure
        encode_video(_failing(5), out, fps=30, size=SIZE)
    assert list(tmp_path.iterdir()) == []


def test_failure_keeps_the_previous_file(tmp_path):
    out = encode_video(_frames(3), tmp_path / "v.mp4", fps=30, size=SIZE)
    before = out.read_bytes()
    with pytest.raises(_Boom):
        encode_video(_failing(5), out, fps=30, size=SIZE, overwrite=True)
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.mp4"]


def test_wrong_frames_and_arguments(tmp_path):
    with pytest.raises(ValueError, match="frame 0"):
        encode_video(_frames(2, size=(80, 90)), tmp_path / "v.mp4", fps=30, size=SIZE)
    with pytest.raises(ConfigError, match="even"):
        encode_video(_frames(2, size=(161, 90)), tmp_path / "v.mp4", fps=30, size=(161, 90))
    with pytest.raises(ConfigError, match="sound"):
        encode_video(_frames(2), tmp_path / "v.gif", fps=25, size=SIZE, audio=np.zeros(100, np.float32))
    with pytest.raises(ConfigError, match="no frames"):
        encode_video(iter(()), tmp_path / "v.mp4", fps=30, size=SIZE)
    assert list(tmp_path.iterdir()) == []
    existing = tmp_path / "x.mp4"
    existing.write_bytes(b"keep")
    with pytest.raises(OutputExistsError):
        encode_video(_frames(2), existing, fps=30, size=SIZE)
    assert existing.read_bytes() == b"keep"


def test_format_inference():
    assert video_format_for("a/b.MP4") == "mp4"
    assert video_format_for("b.gif", "gif") == "gif"
    with pytest.raises(ConfigError, match="mp4 or .gif"):
        video_format_for("b.avi")
    with pytest.raises(ConfigError, match="does not end"):
        video_format_for("b.gif", "mp4")
    with pytest.raises(ConfigError, match="mp4, gif"):
        video_format_for("b.webm", "webm")
