"""Frame-wise analysis of a whole recording in bounded memory, chunk by chunk."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from motioncraft.audio.load import DEFAULT_MAX_SECONDS, AudioSource, iter_frame_chunks


def analyze_in_chunks(
    source: AudioSource,
    sample_rate: int | None,
    analyze: Callable[[np.ndarray], Sequence[np.ndarray]],
    *,
    target_sr: int,
    hop_length: int,
    context_frames: int,
    chunk_frames: int = 1800,
    max_seconds: float | None = DEFAULT_MAX_SECONDS,
) -> tuple[np.ndarray, ...]:
    """Run ``analyze`` on each :func:`~motioncraft.audio.iter_frame_chunks` chunk and join the results.

    ``analyze(samples)`` returns arrays whose last axis is the chunk's centred frames (context included);
    each is cut to the chunk's own frames and joined along that axis, so the result has ``T`` frames, the
    recording's. Equal to analysing the whole zero-padded signal when ``context_frames`` covers the
    analysis window and any frame-to-frame dependency.
    """
    pieces: list[list[np.ndarray]] = []
    chunks = iter_frame_chunks(
        source,
        sample_rate,
        target_sr=target_sr,
        hop_length=hop_length,
        context_frames=context_frames,
        chunk_frames=chunk_frames,
        max_seconds=max_seconds,
    )
    for chunk in chunks:
        keep = slice(context_frames, context_frames + chunk.num_frames)
        pieces.append([np.asarray(a)[..., keep] for a in analyze(chunk.samples)])
    return tuple(np.concatenate(parts, axis=-1) for parts in zip(*pieces, strict=True))
