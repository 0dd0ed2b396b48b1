"""Read any audio a user has into a validated mono float32 signal at a chosen sample rate.

Files are decoded by ``soundfile`` (libsndfile >= 1.1: WAV PCM/float/8-bit, FLAC, OGG Vorbis/Opus, MP3,
AIFF, ...). What libsndfile does not recognise -- phone and browser recordings (M4A/AAC, WebM/Opus), the
sound track of a video (MP4, MOV, MKV, ...) -- is decoded by FFmpeg through PyAV (``av``, whose wheels bundle
FFmpeg: no system ffmpeg is needed). The format is detected from the content, never from the name, so MP3
data inside a ``.wav`` file loads. Channels are averaged to mono, then resampled with soxr (the anti-aliased
"HQ" resampler librosa uses by default).

Memory is bounded: files are decoded and resampled in blocks of ``block_seconds`` (``iter_audio``), so
reading holds the output plus one block, never a full-rate multi-channel copy. ``iter_frame_chunks``
goes further and hands feature extractors frame-aligned, overlapping chunks, so a 2-hour file is
processed with memory independent of its length.

Every problem with the input raises :class:`~motioncraft.errors.InputFileError` naming the file:
missing, not a regular file, unreadable, empty, not audio, a video without a sound track, corrupt or
truncated, no samples, NaN/inf samples, shorter than :data:`MIN_SECONDS`, longer than ``max_seconds``
(default :data:`DEFAULT_MAX_SECONDS`), or silent (peak below :data:`SILENCE_PEAK`).
"""

from __future__ import annotations

import hashlib
import io
import math
import os
import struct
from collections.abc import Generator, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO, NamedTuple

import numpy as np
import soundfile as sf
import soxr

from motioncraft.errors import ConfigError, InputFileError

#: Shortest accepted input, in seconds (a few motion frames).
MIN_SECONDS = 0.1
#: Default longest accepted input, in seconds (2 hours); pass ``max_seconds=None`` for no limit.
DEFAULT_MAX_SECONDS = 2 * 60 * 60.0
#: An input whose peak |sample| (full scale = 1.0) stays below this is "silent": -80 dBFS, about
#: three steps of 16-bit PCM, i.e. digital silence or dither only.
SILENCE_PEAK = 1e-4
#: The most channels a 2-D array may have; the longer axis of a 2-D array is time.
MAX_ARRAY_CHANNELS = 64
#: Samples are decoded and resampled in blocks of this many seconds.
BLOCK_SECONDS = 5.0
#: A file that decodes to fewer frames than its header declares, by more than this fraction
#: (or half a second, whichever is larger), is reported as truncated.
TRUNCATION_TOLERANCE = 0.02

_ARRAY_NAME = "<audio array>"
_MP3_MIN_LIBSNDFILE = "1.1.0"

# libsndfile error codes (sndfile.h) -> what the user reads.
_OPEN_ERRORS = {
    1: "is not an audio file in a format libsndfile recognises (WAV, FLAC, OGG, MP3, AIFF, ...)",
    3: "is corrupt or truncated (the audio format is recognised but the file is malformed)",
    4: "uses an audio encoding this libsndfile cannot decode",
}
# ... of which these are handed to FFmpeg (PyAV): not recognised, or an encoding libsndfile lacks
_FFMPEG_FALLBACK_CODES = frozenset({1, 4})
_NOT_AUDIO = (
    "is not an audio file in a format libsndfile or FFmpeg recognises (WAV, FLAC, OGG, MP3, M4A/AAC, "
    "WebM/Opus, or a video with a sound track)"
)

# Integer sample types -> (offset, scale) mapping them to [-1, 1).
_INT_SCALES = {
    np.dtype(np.uint8): (128.0, 128.0),
    np.dtype(np.int8): (0.0, 128.0),
    np.dtype(np.int16): (0.0, 32768.0),
    np.dtype(np.int32): (0.0, 2147483648.0),
}


@dataclass(frozen=True)
class AudioInfo:
    """What an audio file's header says."""

    path: Path
    sample_rate: int
    channels: int
    frames: int
    format: str
    subtype: str

    @property
    def duration(self) -> float:
        """Length in seconds."""
        return self.frames / self.sample_rate


class FrameChunk(NamedTuple):
    """Samples for frames ``start_frame .. start_frame + num_frames`` with ``context_frames`` on each side.

    ``samples`` spans absolute samples ``[(start_frame - c) * hop, (start_frame + num_frames + c) * hop)``
    with zeros outside the signal, so frame ``j`` of a centred (``center=True``) analysis of ``samples`` is
    absolute frame ``start_frame - c + j``: keep ``[c : c + num_frames]``.
    """

    start_frame: int
    num_frames: int
    samples: np.ndarray


AudioSource = str | os.PathLike[str] | np.ndarray


# -- public API -----------------------------------------------------------------------------


def audio_info(path: str | os.PathLike[str]) -> AudioInfo:
    """Read only the header of an audio file (for FFmpeg-decoded files ``frames`` is the container's estimate)."""
    reader = _open_file_reader(Path(path), None)
    with reader:
        return reader.info


def audio_duration(path: str | os.PathLike[str]) -> float:
    """Duration of an audio file in seconds, from its header (cheap: nothing is decoded)."""
    return audio_info(path).duration


def audio_sha256(path: str | os.PathLike[str]) -> str:
    """Hex SHA-256 of the file's bytes (to cache features or record provenance)."""
    path = Path(path)
    with _open_file(path) as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


def load_audio(
    source: AudioSource,
    sample_rate: int | None = None,
    target_sr: int = 16000,
    mono: bool = True,
    max_seconds: float | None = DEFAULT_MAX_SECONDS,
) -> tuple[np.ndarray, int]:
    """Load ``source`` as float32 samples at ``target_sr``; return ``(samples, target_sr)``.

    ``source`` is a file path (any format libsndfile reads, detected by content) or an array of samples:
    1-D ``(N,)``, or 2-D with time on the longer axis, i.e. ``(N, C)`` (soundfile's layout) or ``(C, N)``
    (torchaudio's) with at most :data:`MAX_ARRAY_CHANNELS` channels. Arrays need ``sample_rate``; integer
    arrays are scaled to [-1, 1). For a file, ``sample_rate`` may be omitted or must equal the file's rate.
    The result is ``(N,)`` when ``mono`` (channels averaged), else ``(N, C)``.
    """
    target_sr = _check_rate(target_sr, "target_sr")
    with _open_source(source, sample_rate) as reader:
        expected = reader.frames * target_sr / reader.sample_rate
        if max_seconds is not None:
            expected = min(expected, max_seconds * target_sr)
        out = np.empty((math.ceil(expected) + 8, *(() if mono else (reader.channels,))), np.float32)
        filled = 0
        for part in _decode(reader, target_sr, mono, max_seconds, BLOCK_SECONDS):
            if filled + len(part) > len(out):  # only when a header under-reports its length
                out = np.concatenate([out, np.empty_like(out[: max(len(part), len(out) // 4)])])
            out[filled : filled + len(part)] = part
            filled += len(part)
    return out[:filled], target_sr


def iter_audio(
    source: AudioSource,
    sample_rate: int | None = None,
    *,
    target_sr: int = 16000,
    mono: bool = True,
    max_seconds: float | None = DEFAULT_MAX_SECONDS,
    block_seconds: float = BLOCK_SECONDS,
) -> Generator[np.ndarray, None, None]:
    """Yield ``source`` as consecutive float32 blocks at ``target_sr`` (arguments as in :func:`load_audio`).

    Length limits are checked from the header before anything is yielded (for MP3, whose header only
    estimates the length, while decoding). Problems only visible once everything is decoded (silence,
    truncation) raise when the iterator is exhausted, so a consumer must drain it before trusting what
    it computed.
    """
    target_sr = _check_rate(target_sr, "target_sr")
    if not block_seconds > 0:
        raise ConfigError(f"block_seconds must be positive, got {block_seconds!r}")
    with _open_source(source, sample_rate) as reader:
        yield from _decode(reader, target_sr, mono, max_seconds, block_seconds)


def iter_frame_chunks(
    source: AudioSource,
    sample_rate: int | None = None,
    *,
    target_sr: int,
    hop_length: int,
    context_frames: int,
    chunk_frames: int = 1800,
    max_seconds: float | None = DEFAULT_MAX_SECONDS,
) -> Iterator[FrameChunk]:
    """Stream mono audio at ``target_sr`` as overlapping, frame-aligned :class:`FrameChunk`s.

    Frame ``t`` is centred on sample ``t * hop_length`` and the signal has ``T = floor(N / hop + 1/2)``
    frames (``N`` samples at ``target_sr``), i.e. ``round(duration * target_sr / hop_length)``. Chunks
    cover frames ``0 .. T`` in order, each at most ``chunk_frames`` long, with ``context_frames`` frames of
    samples (zeros beyond the signal) on both sides. A centred analysis of each chunk therefore equals the
    same analysis of the whole zero-padded signal whenever its window and any frame-to-frame dependencies
    fit inside the context. Memory is bounded by ``chunk_frames`` and the block size, not by the length.
    """
    if hop_length < 1 or context_frames < 0 or chunk_frames < 1:
        raise ConfigError("hop_length and chunk_frames must be >= 1 and context_frames >= 0")
    pad = context_frames * hop_length
    buffer = np.zeros(pad, np.float32)  # zeros before the signal start
    buffer_start = -pad  # absolute index of buffer[0]
    start = total = 0
    for block in iter_audio(source, sample_rate, target_sr=target_sr, max_seconds=max_seconds):
        total += len(block)
        buffer = np.concatenate([buffer, block])
        while buffer_start + len(buffer) >= (start + chunk_frames) * hop_length + pad:
            end = (start + chunk_frames) * hop_length + pad - buffer_start
            yield FrameChunk(start, chunk_frames, buffer[(start * hop_length - pad) - buffer_start : end])
            start += chunk_frames
            cut = start * hop_length - pad - buffer_start
            buffer, buffer_start = buffer[cut:], buffer_start + cut
    num_frames = (total + hop_length // 2) // hop_length
    while start < num_frames:
        count = min(chunk_frames, num_frames - start)
        end = (start + count) * hop_length + pad - buffer_start
        if end > len(buffer):
            buffer = np.concatenate([buffer, np.zeros(end - len(buffer), np.float32)])
        yield FrameChunk(start, count, buffer[(start * hop_length - pad) - buffer_start : end])
        start += count


def _decode(
    reader: _Reader, target_sr: int, mono: bool, max_seconds: float | None, block_seconds: float
) -> Iterator[np.ndarray]:
    """Validate, downmix and resample ``reader``'s blocks (the body of :func:`iter_audio`)."""
    name, rate, declared = reader.name, reader.sample_rate, reader.frames
    if reader.exact_length:  # MP3 headers only estimate the length: check it once decoded
        if declared == 0:
            raise InputFileError("contains no audio samples", path=name)
        _check_length(name, declared / rate, max_seconds)
    channels = 1 if mono else reader.channels
    resampler = None if rate == target_sr else soxr.ResampleStream(rate, target_sr, channels, "float32", "HQ")
    peak, done = 0.0, 0
    for block in reader.blocks(max(1, int(block_seconds * rate))):
        with np.errstate(invalid="ignore", over="ignore"):
            suspicious = not np.isfinite(block.sum())  # NaN/inf propagate into the sum (huge samples overflow it)
        if suspicious:
            bad = np.flatnonzero(~np.isfinite(block).all(axis=1))
            if not len(bad):
                raise InputFileError(
                    f"has sample values too large to be audio (|x| up to {np.abs(block).max():.3g}; full scale is 1)",
                    path=name,
                )
            first = (done + int(bad[0])) / rate
            raise InputFileError(f"contains NaN or infinite samples (first at {first:.3f} s)", path=name)
        done += len(block)
        if max_seconds is not None and done > max_seconds * rate:
            _check_length(name, done / rate, max_seconds)
        peak = max(peak, float(block.max(initial=0.0)), -float(block.min(initial=0.0)))
        samples = block.mean(axis=1, dtype=np.float32) if mono else block
        if resampler is None and samples is block:
            samples = block.copy()  # file readers reuse their block buffer
        elif resampler is not None:
            samples = resampler.resample_chunk(np.ascontiguousarray(samples))
        if len(samples):
            yield samples
    if resampler is not None:
        tail = resampler.resample_chunk(np.zeros(0 if mono else (0, channels), np.float32), last=True)
        if len(tail):
            yield tail
    if done == 0:
        raise InputFileError("contains no audio samples", path=name)
    if done < declared - max(TRUNCATION_TOLERANCE * declared, 0.5 * rate):
        raise InputFileError(
            f"is truncated or corrupt: its header declares {declared / rate:.2f} s but only "
            f"{done / rate:.2f} s could be decoded",
            path=name,
        )
    _check_length(name, done / rate, max_seconds)
    if peak < SILENCE_PEAK:
        raise InputFileError(
            f"is silent (peak |sample| {peak:.2g} is below {SILENCE_PEAK:g}, i.e. -80 dBFS)", path=name
        )


# -- sources --------------------------------------------------------------------------------


class _Reader:
    """A decoded source: its rate, channel count, declared length and a block iterator of (n, C) float32."""

    def __init__(self, name: str | Path, sample_rate: int, channels: int, frames: int, exact_length: bool):
        self.name, self.sample_rate, self.channels = name, sample_rate, channels
        self.frames, self.exact_length = frames, exact_length

    def blocks(self, blocksize: int) -> Iterator[np.ndarray]:  # pragma: no cover - overridden
        raise NotImplementedError

    def __enter__(self) -> _Reader:
        return self

    def __exit__(self, *exc: object) -> None:
        return None


class _FileReader(_Reader):
    def __init__(self, path: Path, sample_rate: int | None):
        self._fh = _open_file(path)
        try:
            self._snd = _open_soundfile(self._fh, path)
        except BaseException:
            self._fh.close()
            raise
        try:
            info = _info_of(self._snd, path)
            if sample_rate is not None and sample_rate != info.sample_rate:
                raise ConfigError(
                    f"sample_rate={sample_rate} was given but the file is {info.sample_rate} Hz; a file's rate "
                    "comes from its header (target_sr sets the output rate)",
                    path=path,
                )
            _check_riff_truncation(self._fh, path, info)
        except BaseException:
            self.__exit__()
            raise
        self.info = info
        super().__init__(path, info.sample_rate, info.channels, info.frames, exact_length=info.format != "MP3")

    def blocks(self, blocksize: int) -> Iterator[np.ndarray]:
        """Blocks are views of one reused buffer: each is only valid until the next is read."""
        done = 0
        buffer = np.empty((blocksize, self.channels), np.float32)
        while True:
            try:
                block = self._snd.read(out=buffer)
            except (sf.LibsndfileError, RuntimeError) as exc:  # libsndfile decode failure mid-stream
                raise InputFileError(
                    "is corrupt or truncated: decoding failed in the block starting at "
                    f"{done / self.sample_rate:.2f} s (libsndfile: {exc})",
                    path=self.name,
                ) from exc
            if not len(block):
                return
            done += len(block)
            yield block

    def __exit__(self, *exc: object) -> None:
        self._snd.close()
        self._fh.close()


class _ArrayReader(_Reader):
    def __init__(self, array: np.ndarray, sample_rate: int | None):
        if sample_rate is None:
            raise ConfigError("an audio array needs sample_rate (samples per second)")
        rate = _check_rate(sample_rate, "sample_rate")
        self._data = _array_as_frames(array)
        super().__init__(_ARRAY_NAME, rate, self._data.shape[1], len(self._data), exact_length=True)

    def blocks(self, blocksize: int) -> Iterator[np.ndarray]:
        for i in range(0, len(self._data), blocksize):
            yield self._data[i : i + blocksize]


class _FFmpegReader(_Reader):
    """The first audio stream of anything FFmpeg demuxes (M4A, WebM, MP4/MOV video, ...), through PyAV.

    The container's stream duration is an estimate (``exact_length=False``): lengths are checked while
    decoding, and the decoded samples are cut to the stream's declared duration when it has one (AAC
    decodes whole 1024-sample frames, i.e. up to 23 ms of encoder padding past the end).
    """

    def __init__(self, path: Path, sample_rate: int | None, refused: InputFileError):
        self._container = _open_with_pyav(path, refused)
        try:
            stream = self._stream(path)
            rate = int(stream.codec_context.sample_rate or stream.rate or 0)
            channels = len(stream.codec_context.layout.channels) if stream.codec_context.layout else 0
            if rate <= 0 or channels <= 0:
                raise InputFileError(f"has an invalid audio stream ({rate} Hz, {channels} channels)", path=path)
            if sample_rate is not None and sample_rate != rate:
                raise ConfigError(
                    f"sample_rate={sample_rate} was given but the file is {rate} Hz; a file's rate "
                    "comes from its header (target_sr sets the output rate)",
                    path=path,
                )
            self._limit = self._declared_frames(stream, rate)
        except BaseException:
            self.__exit__()
            raise
        self._stream_ref = stream
        self.info = AudioInfo(
            path,
            rate,
            channels,
            self._limit or 0,
            _format_name(self._container.format.name, path),
            stream.codec_context.name.upper(),
        )
        super().__init__(path, rate, channels, self._limit or 0, exact_length=False)

    def _stream(self, path: Path):
        audio = self._container.streams.audio
        if not audio:
            kinds = sorted({s.type for s in self._container.streams})
            if "video" in kinds:
                raise InputFileError("is a video without a sound track (no audio stream to read)", path=path)
            raise InputFileError(_NOT_AUDIO, path=path)
        return audio[0]

    def _declared_frames(self, stream, rate: int) -> int | None:
        if stream.duration is not None and stream.time_base is not None:
            return round(float(stream.duration * stream.time_base) * rate)
        if self._container.duration is not None:  # microseconds
            return round(self._container.duration * rate / 1_000_000)
        return None

    def blocks(self, blocksize: int) -> Iterator[np.ndarray]:
        import av

        resampler = av.AudioResampler(format="flt", layout=self._stream_ref.codec_context.layout)
        pending: list[np.ndarray] = []
        held = done = 0
        limit = self._limit
        try:
            for frame in self._container.decode(self._stream_ref):
                for out in resampler.resample(frame):
                    samples = out.to_ndarray().reshape(-1, self.channels)  # packed float32: (1, n * C)
                    if limit is not None:
                        samples = samples[: max(0, limit - done - held)]
                    pending.append(samples)
                    held += len(samples)
                if held >= blocksize:
                    block = np.concatenate(pending)
                    done, held, pending = done + len(block), 0, []
                    yield block
        except av.error.FFmpegError as exc:
            raise InputFileError(
                f"is corrupt or truncated: decoding failed after {(done + held) / self.sample_rate:.2f} s (FFmpeg: {exc})",
                path=self.name,
            ) from exc
        if pending:
            yield np.concatenate(pending)

    def __exit__(self, *exc: object) -> None:
        self._container.close()


def _format_name(demuxer: str, path: Path) -> str:
    """FFmpeg names demuxers by family ("mov,mp4,m4a,3gp,3g2,mj2"): the member the file's suffix names, or the first."""
    names = demuxer.split(",")
    suffix = path.suffix.lower().lstrip(".")
    return (suffix if suffix in names else names[0]).upper()


def _open_with_pyav(path: Path, refused: InputFileError):
    """``av.open(path)``; FFmpeg's refusal (or PyAV's absence) is an InputFileError naming the file."""
    try:
        import av
    except ImportError:
        raise InputFileError(
            f"{refused.reason}; formats such as M4A/AAC, WebM/Opus and video sound tracks need PyAV: pip install av",
            path=path,
        ) from None
    try:
        return av.open(str(path), mode="r")
    except (av.error.FFmpegError, ValueError, OSError, UnicodeDecodeError) as exc:
        detail = getattr(exc, "strerror", None) or str(exc)
        raise InputFileError(f"{_NOT_AUDIO} (FFmpeg: {detail})", path=path) from refused


class _Refused(InputFileError):
    """libsndfile does not recognise the file (or lacks its encoding): FFmpeg may still read it."""


def _open_file_reader(path: Path, sample_rate: int | None) -> _FileReader | _FFmpegReader:
    try:
        return _FileReader(path, sample_rate)
    except _Refused as refused:
        return _FFmpegReader(path, sample_rate, refused)


def _open_source(source: AudioSource, sample_rate: int | None) -> _Reader:
    if isinstance(source, np.ndarray):
        return _ArrayReader(source, sample_rate)
    if isinstance(source, str | os.PathLike):
        return _open_file_reader(Path(source), sample_rate)
    raise ConfigError(f"audio source must be a file path or a numpy array, got {type(source).__name__}")


def _array_as_frames(array: np.ndarray) -> np.ndarray:
    """A 1-D/2-D sample array as C-contiguous float32 ``(N, C)``."""
    if array.ndim == 1:
        array = array[:, None]
    elif array.ndim == 2:
        short, long_ = sorted(array.shape)
        if short > MAX_ARRAY_CHANNELS or short == long_:
            raise InputFileError(
                f"a 2-D audio array must be (N, C) or (C, N) with at most {MAX_ARRAY_CHANNELS} channels and "
                f"more samples than channels; got shape {array.shape}",
                path=_ARRAY_NAME,
            )
        if array.shape[0] == short:
            array = array.T
    else:
        raise InputFileError(f"an audio array must be 1-D or 2-D, got shape {array.shape}", path=_ARRAY_NAME)
    if array.dtype in _INT_SCALES:
        offset, scale = _INT_SCALES[array.dtype]
        array = (array.astype(np.float32) - offset) / scale
    elif not np.issubdtype(array.dtype, np.floating):
        raise InputFileError(f"audio samples must be float or integer PCM, got dtype {array.dtype}", path=_ARRAY_NAME)
    return np.ascontiguousarray(array, dtype=np.float32)


def _open_file(path: Path) -> io.BufferedReader:
    """Open ``path`` for reading, turning every file-system problem into an InputFileError."""
    if not path.exists():
        raise InputFileError("does not exist", path=path)
    if not path.is_file():
        raise InputFileError("is not a regular file", path=path)
    try:
        fh = path.open("rb")
    except PermissionError as exc:
        raise InputFileError("cannot be read: permission denied", path=path) from exc
    except OSError as exc:
        raise InputFileError(f"cannot be read: {exc.strerror or exc}", path=path) from exc
    if os.fstat(fh.fileno()).st_size == 0:
        fh.close()
        raise InputFileError("is empty (0 bytes)", path=path)
    return fh


def _open_soundfile(fh: BinaryIO, path: Path) -> sf.SoundFile:
    try:
        return sf.SoundFile(fh)
    except sf.LibsndfileError as exc:
        if _looks_like_mp3(fh) and "MP3" not in sf.available_formats():
            raise _Refused(
                f"holds MP3 data but this libsndfile ({sf.__libsndfile_version__}) cannot decode MP3; "
                f"install soundfile >= 0.12.1, whose wheels bundle libsndfile >= {_MP3_MIN_LIBSNDFILE}",
                path=path,
            ) from exc
        reason = _OPEN_ERRORS.get(
            exc.code, f"cannot be decoded as audio; it may be corrupt or truncated (libsndfile: {exc.error_string})"
        )
        raise (_Refused if exc.code in _FFMPEG_FALLBACK_CODES else InputFileError)(reason, path=path) from exc
    except (RuntimeError, TypeError, ValueError) as exc:
        raise InputFileError(f"cannot be decoded as audio ({exc})", path=path) from exc


def _info_of(snd: sf.SoundFile, path: Path) -> AudioInfo:
    if snd.samplerate <= 0 or snd.channels <= 0:
        raise InputFileError(f"has an invalid header ({snd.samplerate} Hz, {snd.channels} channels)", path=path)
    return AudioInfo(path, int(snd.samplerate), int(snd.channels), int(snd.frames), snd.format, snd.subtype)


def _looks_like_mp3(fh: BinaryIO) -> bool:
    fh.seek(0)
    head = fh.read(3)
    return head == b"ID3" or (len(head) >= 2 and head[0] == 0xFF and head[1] & 0xE0 == 0xE0)


def _check_riff_truncation(fh: BinaryIO, path: Path, info: AudioInfo) -> None:
    """Refuse a WAV whose ``data`` chunk is shorter than declared (libsndfile silently shortens it)."""
    if info.format not in ("WAV", "WAVEX"):
        return
    size = os.fstat(fh.fileno()).st_size
    position = fh.tell()
    try:
        fh.seek(0)
        if fh.read(4) != b"RIFF":
            return
        fh.seek(12)
        for _ in range(64):  # walk the chunk list up to the data chunk
            header = fh.read(8)
            if len(header) < 8:
                return
            chunk_id, chunk_size = header[:4], struct.unpack("<I", header[4:])[0]
            if chunk_id == b"data":
                available = size - fh.tell()
                if chunk_size not in (0, 0xFFFFFFFF) and chunk_size > available:
                    raise InputFileError(
                        f"is truncated: its header declares {chunk_size} bytes of samples but only {available} "
                        "are present",
                        path=path,
                    )
                return
            fh.seek(chunk_size + (chunk_size & 1), os.SEEK_CUR)
    finally:
        fh.seek(position)


# -- checks ---------------------------------------------------------------------------------


def _check_rate(rate: object, name: str) -> int:
    if isinstance(rate, bool) or not isinstance(rate, int | np.integer) or not 0 < rate <= 1_000_000:
        raise ConfigError(f"{name} must be a positive integer number of samples per second, got {rate!r}")
    return int(rate)


def _check_length(name: str | Path, seconds: float, max_seconds: float | None) -> None:
    if seconds < MIN_SECONDS:
        raise InputFileError(f"is too short ({seconds:.3f} s; at least {MIN_SECONDS} s is needed)", path=name)
    if max_seconds is not None and seconds > max_seconds:
        raise InputFileError(
            f"is too long ({seconds:.1f} s; the limit is {max_seconds:g} s, raise it with max_seconds)", path=name
        )
