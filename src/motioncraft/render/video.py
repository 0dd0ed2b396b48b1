"""Encode RGB frames to MP4 (H.264, yuv420p, optional AAC sound) or GIF, atomically; probe what was written.

MP4 goes through the ffmpeg binary that ships with ``imageio-ffmpeg`` (no system ffmpeg needed); GIF through
imageio's pillow plugin, each frame quantised to its own 256-colour palette (1 byte a pixel in memory until
the file is saved). Audio is decoded with :func:`motioncraft.audio.load_audio`, resampled to
:data:`AUDIO_RATE`, trimmed or padded with silence to exactly the video's duration and muxed as AAC.

GIF frame delays are whole centiseconds, so :func:`gif_fps` picks the highest rate <= the motion's whose
delay is exact (30 fps -> 25 fps, 20 -> 20, 60 -> 50).
"""

from __future__ import annotations

import errno
import math
import re
import subprocess
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from motioncraft.errors import ConfigError, InputFileError, MotionCraftError
from motioncraft.io.atomic import atomic_path

__all__ = [
    "AUDIO_RATE",
    "VIDEO_FORMATS",
    "AudioInput",
    "VideoInfo",
    "check_size",
    "encode_video",
    "gif_fps",
    "prepare_audio",
    "probe_video",
    "video_format_for",
]

VIDEO_FORMATS: tuple[str, ...] = ("mp4", "gif")
AUDIO_RATE = 44100
AUDIO_BITRATE = "160k"
#: imageio-ffmpeg quality 0..10 (8 -> x264 CRF 10: crisp lines, small files for flat-colour previews).
MP4_QUALITY = 8

AudioInput = str | Path | tuple[np.ndarray, int]


@dataclass(frozen=True)
class VideoInfo:
    """What ffmpeg reports about a video file."""

    num_frames: int
    seconds: float
    width: int
    height: int
    video_codec: str
    audio_codec: str | None

    @property
    def has_audio(self) -> bool:
        return self.audio_codec is not None


def video_format_for(path: str | Path, fmt: str | None = None) -> str:
    """Validate ``fmt`` against ``path``'s suffix, or infer it from the suffix when None."""
    suffix = Path(path).suffix.lower().lstrip(".")
    if fmt is None:
        if suffix not in VIDEO_FORMATS:
            raise ConfigError(f"cannot tell the video format from {Path(path).name!r}; use a .mp4 or .gif output name")
        return suffix
    if fmt not in VIDEO_FORMATS:
        raise ConfigError(f"unknown video format {fmt!r}; expected one of {', '.join(VIDEO_FORMATS)}")
    if suffix != fmt:
        raise ConfigError(f"output {Path(path).name!r} does not end in .{fmt} (the requested format)")
    return fmt


def gif_fps(fps: float) -> float:
    """The highest frame rate <= ``fps`` whose frame delay is a whole number of centiseconds."""
    return 100.0 / math.ceil(100.0 / fps - 1e-9)


def prepare_audio(audio: AudioInput, seconds: float, *, sample_rate: int = AUDIO_RATE) -> np.ndarray:
    """Mono float32 samples at ``sample_rate``, trimmed or zero-padded to ``seconds`` exactly.

    ``audio`` is a file path (any format :func:`~motioncraft.audio.load_audio` reads) or ``(samples, rate)``.
    Only the first ``seconds`` of a file are decoded, so memory and time follow the clip, not the file (a
    2-hour recording behind a 10-second motion costs 10 seconds of audio). Problems raise
    :class:`InputFileError` naming the file.
    """
    from motioncraft.audio import iter_audio, load_audio

    n = round(seconds * sample_rate)
    out = np.zeros(n, dtype=np.float32)
    if isinstance(audio, tuple):
        if len(audio) != 2:
            raise ConfigError("audio must be a path or a (samples, sample_rate) pair")
        samples, _ = load_audio(np.asarray(audio[0]), sample_rate=audio[1], target_sr=sample_rate, max_seconds=None)
        out[: min(n, len(samples))] = samples[:n]
        return out
    blocks = iter_audio(Path(audio), target_sr=sample_rate, max_seconds=None)
    filled = 0
    try:
        for block in blocks:
            take = min(len(block), n - filled)
            out[filled : filled + take] = block[:take]
            filled += take
            if filled >= n:
                break
    finally:
        blocks.close()
    return out


def encode_video(
    frames: Iterable[np.ndarray],
    path: str | Path,
    *,
    fps: float,
    size: tuple[int, int],
    fmt: str | None = None,
    audio: np.ndarray | None = None,
    audio_rate: int = AUDIO_RATE,
    overwrite: bool = False,
) -> Path:
    """Write RGB ``frames`` (each ``(H, W, 3)`` uint8, ``size=(W, H)``) to ``path`` through an atomic rename.

    ``audio``: mono samples at ``audio_rate`` (see :func:`prepare_audio`), MP4 only. If anything fails
    (including the frame iterator raising), no file is left at ``path``.
    """
    fmt = video_format_for(path, fmt)
    width, height = check_size(size, fmt)
    if audio is not None and fmt != "mp4":
        raise ConfigError(f"{fmt} files cannot carry sound; write an .mp4 to include the audio")
    encoder = _ENCODERS[fmt]
    path = Path(path)
    with atomic_path(path, overwrite=overwrite) as tmp:
        try:
            encoder(
                _checked(frames, width, height), tmp, fps=fps, size=(width, height), audio=audio, audio_rate=audio_rate
            )
        except _EncoderFailed as exc:
            raise MotionCraftError(f"encoding the {fmt.upper()} failed ({exc})", path=path) from exc.__cause__
    return path


class _EncoderFailed(Exception):
    """The encoder library (not the frame source) failed; the message is its first line."""


def _encoder_call(fn, *args, **kwargs):
    """Call an imageio(-ffmpeg) function, turning its failures (OSError/RuntimeError) into :class:`_EncoderFailed`."""
    try:
        return fn(*args, **kwargs)
    except (OSError, RuntimeError) as exc:
        if getattr(exc, "errno", None) == errno.ENOSPC:
            raise
        text = str(exc).strip()
        raise _EncoderFailed(text.splitlines()[0] if text else type(exc).__name__) from exc


def probe_video(path: str | Path) -> VideoInfo:
    """Frame count, duration, size and codecs of a video, from the bundled ffmpeg."""
    ffmpeg = _imageio_ffmpeg()
    path = Path(path)
    if not path.is_file():
        raise InputFileError("does not exist or is not a file", path=path)
    result = subprocess.run(
        [ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path)],
        capture_output=True,
        text=True,
        errors="replace",
        check=False,
    )
    video = re.search(r"Stream #\S+.*?: Video: (\w+).*?, (\d+)x(\d+)", result.stderr)
    audio = re.search(r"Stream #\S+.*?: Audio: (\w+)", result.stderr)
    if video is None:
        raise InputFileError("has no video stream ffmpeg can read", path=path)
    try:
        frames, seconds = ffmpeg.count_frames_and_secs(str(path))
    except RuntimeError as exc:
        raise InputFileError(f"cannot be decoded by ffmpeg ({str(exc).splitlines()[0]})", path=path) from None
    return VideoInfo(
        int(frames),
        float(seconds),
        int(video.group(2)),
        int(video.group(3)),
        video.group(1),
        audio.group(1) if audio else None,
    )


# --------------------------------------------------------------------------- encoders
def _write_mp4(
    frames: Iterable[np.ndarray],
    tmp: Path,
    *,
    fps: float,
    size: tuple[int, int],
    audio: np.ndarray | None,
    audio_rate: int,
) -> None:
    ffmpeg = _imageio_ffmpeg()
    with tempfile.TemporaryDirectory(prefix="motioncraft-audio-") as scratch:
        audio_path = None
        if audio is not None:
            import soundfile as sf

            audio_path = str(Path(scratch) / "audio.wav")
            sf.write(audio_path, audio, audio_rate, subtype="PCM_16")
        writer = ffmpeg.write_frames(
            str(tmp),
            size,
            fps=fps,
            codec="libx264",
            pix_fmt_out="yuv420p",
            quality=MP4_QUALITY,
            macro_block_size=2,
            ffmpeg_log_level="error",
            output_params=["-movflags", "+faststart", *(["-b:a", AUDIO_BITRATE] if audio is not None else [])],
            audio_path=audio_path,
            audio_codec="aac" if audio is not None else None,
        )
        try:
            _encoder_call(writer.send, None)
            for frame in frames:  # errors of the frame source propagate unchanged
                _encoder_call(writer.send, frame)
        finally:
            writer.close()


def _write_gif(
    frames: Iterable[np.ndarray],
    tmp: Path,
    *,
    fps: float,
    size: tuple[int, int],
    audio: np.ndarray | None,
    audio_rate: int,
) -> None:
    del size, audio, audio_rate
    iio = _imageio_v3()
    delay_ms = 1000.0 / fps
    # on an error the partial file is written to the temporary path, which atomic_path then deletes
    with _encoder_call(iio.imopen, tmp, "w", extension=".gif", plugin="pillow") as gif:
        for frame in frames:
            _encoder_call(gif.write, frame, is_batch=False, duration=delay_ms, loop=0, bits=8)


_ENCODERS = {"mp4": _write_mp4, "gif": _write_gif}


def _checked(frames: Iterable[np.ndarray], width: int, height: int) -> Iterable[np.ndarray]:
    count = 0
    for frame in frames:
        frame = np.asarray(frame)
        if frame.shape != (height, width, 3) or frame.dtype != np.uint8:
            raise ValueError(f"frame {count} is {frame.dtype} {frame.shape}, expected uint8 {(height, width, 3)}")
        count += 1
        yield np.ascontiguousarray(frame)
    if count == 0:
        raise ConfigError("no frames to encode")


def check_size(size: tuple[int, int], fmt: str) -> tuple[int, int]:
    """``(width, height)`` as ints, or a :class:`ConfigError` (out of range; odd for MP4's yuv420p)."""
    try:
        width, height = (int(v) for v in size)
    except (TypeError, ValueError):
        raise ConfigError(f"size must be (width, height) in pixels, got {size!r}") from None
    if width < 16 or height < 16 or width > 7680 or height > 4320:
        raise ConfigError(f"size {width}x{height} is out of range (16x16 to 7680x4320)")
    if fmt == "mp4" and (width % 2 or height % 2):
        raise ConfigError(f"MP4 (yuv420p) needs an even width and height, got {width}x{height}")
    return width, height


def _imageio_ffmpeg():
    try:
        import imageio_ffmpeg
    except ImportError:
        raise MotionCraftError("writing MP4 needs imageio-ffmpeg: pip install 'motioncraft[render]'") from None
    return imageio_ffmpeg


def _imageio_v3():
    try:
        import imageio.v3 as iio
    except ImportError:
        raise MotionCraftError("writing GIF needs imageio: pip install 'motioncraft[render]'") from None
    return iio
