"""Live motion for the web app: a browser's microphone chunks in, the 3D view follows (the page's Live tab).

:class:`LiveSession` wraps one :class:`~motioncraft.generation.streaming.MotionStream` per browser session. It
takes what a browser sends (any sample rate, mono or interleaved channels, int16 or float), keeps only the last
``view_seconds`` of motion for the view, and times each chunk, so memory stays flat however long someone talks.
Like :mod:`.session`, it imports no web framework.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from motioncraft.errors import ConfigError, InputFileError
from motioncraft.generation.streaming import PCM_SCALES
from motioncraft.motion.layout import FPS

__all__ = ["LiveSession", "LiveUpdate", "mono"]


@dataclass(frozen=True)
class LiveUpdate:
    """What one push (or the end) gave: ``viewer`` is the 3D view's HTML of the recent motion, playing from the
    newest chunk's first frame (None when the push completed no motion); ``latency`` the seconds from the
    push's arrival to its motion (None likewise)."""

    viewer: str | None
    new_frames: int
    frames_out: int
    seconds_in: float
    latency: float | None

    def status(self) -> str:
        """One line for the page: audio received, motion out, the last chunk's latency."""
        line = f"{self.seconds_in:.1f} s of audio in, {self.frames_out / FPS:.1f} s of motion out"
        return line + (f"; last chunk {self.latency:.2f} s after its audio" if self.latency is not None else "")


def mono(samples: Any) -> np.ndarray:
    """``samples`` as 1-D float32 in [-1, 1]: int16/int32 PCM scaled, ``(n, channels)`` (a browser's layout)
    averaged over channels."""
    array = np.asarray(samples)
    if array.dtype in PCM_SCALES:
        array = array.astype(np.float32) / PCM_SCALES[array.dtype]
    elif array.dtype.kind != "f":
        raise InputFileError(
            f"has samples of type {array.dtype}; expected float or int16/int32 PCM", path="<microphone>"
        )
    if array.ndim == 2:
        array = array.mean(axis=1)
    elif array.ndim != 1:
        raise InputFileError(f"must be 1-D or (samples, channels), got shape {array.shape}", path="<microphone>")
    return np.ascontiguousarray(array, dtype=np.float32)


class LiveSession:
    """One live stream on ``pipeline``: :meth:`push` browser chunks, :meth:`finish` at the end of recording.

    ``text``, ``seed``, ``steps``, ``hop`` and ``modality`` are :class:`~motioncraft.generation.streaming.MotionStream`'s
    (``lookahead="pad"``: each chunk's motion comes out as soon as it is sampled). ``view_seconds`` bounds the
    motion kept for the view.
    """

    def __init__(
        self,
        pipeline: Any,
        *,
        sample_rate: int,
        text: str | None = None,
        seed: int = 0,
        steps: int | None = None,
        hop: int | None = 30,
        modality: str | None = None,
        view_seconds: float = 10.0,
    ):
        from motioncraft.generation.streaming import MotionStream

        if not view_seconds > 0:
            raise ConfigError(f"view_seconds must be positive, got {view_seconds!r}")
        self.stream = MotionStream(
            pipeline,
            sample_rate=int(sample_rate),
            modality=modality,
            text=(text or "").strip() or None,
            seed=int(seed),
            steps=steps,
            hop=hop,
            lookahead="pad",
        )
        self.stream.warm_up()  # at session start, not in the first microphone chunk's latency
        self.sample_rate = int(sample_rate)
        self.max_frames = max(1, round(view_seconds * FPS))
        self._recent: deque[Any] = deque()  # motion chunks, the newest last, at most max_frames frames in all
        self._recent_frames = 0
        self._received = 0

    @property
    def frames_out(self) -> int:
        return self.stream.frames_out

    def push(self, samples: Any, sample_rate: int | None = None) -> LiveUpdate:
        """Add one browser chunk (its rate must be the session's); returns the motion it completed, if any."""
        if sample_rate is not None and int(sample_rate) != self.sample_rate:
            raise InputFileError(
                f"changed sample rate from {self.sample_rate} to {sample_rate} Hz mid-stream; start a new one",
                path="<microphone>",
            )
        arrived = time.perf_counter()
        chunk = mono(samples)
        self._received += len(chunk)
        return self._update(self.stream.push(chunk), arrived)

    def finish(self) -> LiveUpdate:
        """End the stream: the motion for the audio not yet covered."""
        arrived = time.perf_counter()
        chunks = self.stream.finish() if self._received else []
        return self._update(chunks, arrived)

    def recent_motion(self) -> Any:
        """The last ``view_seconds`` of motion as one :class:`~motioncraft.motion.motion.Motion` (None before any)."""
        import torch

        from motioncraft.motion.motion import Motion

        if not self._recent:
            return None
        first = self._recent[0]
        data = torch.cat([m.data for m in self._recent])[-self.max_frames :]
        meta = {**first.meta, "stream_start": int(self.stream.frames_out - data.shape[0])}
        return Motion(data=data, fps=first.fps, meta=meta)

    def state_sizes(self) -> dict[str, int]:
        """What the session holds (bounded): the stream's own state and the frames kept for the view."""
        return {**self.stream.state_sizes(), "view_frames": self._recent_frames}

    def _update(self, chunks: list[Any], arrived: float) -> LiveUpdate:
        from motioncraft.motion.display import motion_viewer_html

        new = sum(m.num_frames for m in chunks)
        for motion in chunks:
            self._recent.append(motion)
            self._recent_frames += motion.num_frames
        # drop whole chunks past the view's length, keeping at least the newest
        while len(self._recent) > 1 and self._recent_frames - self._recent[0].num_frames >= self.max_frames:
            self._recent_frames -= self._recent.popleft().num_frames
        seconds_in = self._received / self.sample_rate
        if not new:
            return LiveUpdate(None, 0, self.frames_out, seconds_in, None)
        recent = self.recent_motion()
        viewer = motion_viewer_html(recent, include_script=False, start=recent.num_frames - new)
        return LiveUpdate(viewer, new, self.frames_out, seconds_in, time.perf_counter() - arrived)
