"""Audio input shared by the speech and music plugins: robust loading, resampling and chunked streaming."""

from motioncraft.audio.analysis import analyze_in_chunks
from motioncraft.audio.load import (
    DEFAULT_MAX_SECONDS,
    MIN_SECONDS,
    SILENCE_PEAK,
    AudioInfo,
    FrameChunk,
    audio_duration,
    audio_info,
    audio_sha256,
    iter_audio,
    iter_frame_chunks,
    load_audio,
)

__all__ = [
    "DEFAULT_MAX_SECONDS",
    "MIN_SECONDS",
    "SILENCE_PEAK",
    "AudioInfo",
    "FrameChunk",
    "analyze_in_chunks",
    "audio_duration",
    "audio_info",
    "audio_sha256",
    "iter_audio",
    "iter_frame_chunks",
    "load_audio",
]
