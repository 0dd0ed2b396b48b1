"""The speech features of a live signal, chunk by chunk, in bounded memory (``ModalitySpec.streamer_ref``).

Frame ``t`` is computed from the same centred 1024-sample window and the same flux against frame ``t - 1``
as :func:`motioncraft_speech.features.extract_features`, so the raw energy (dBFS) and the onset channel equal
whole-file extraction up to float32 rounding. Look-ahead: frame ``t`` is *final* once the analysis samples up
to ``(t + 1) * 512`` have arrived (one frame, 33 ms, after its centre), plus the resampler's delay when the
input is not at 15,360 Hz. :meth:`SpeechFeatureStream.pending` gives the frames the audio received so far
spans but whose look-ahead is missing, computed as if the signal ended there (the zeros whole-file
extraction sees at a file's end).

The one difference is the energy reference. A file's energy is relative to its own loud-speech level (the
95th percentile of the whole file), which a live signal does not know yet: the stream uses the 95th
percentile of the last ``loudness_seconds`` of energy so far (the whole file's value once the stream has
seen all of a file no longer than that), or a fixed ``reference_db`` when given. The energy channel
therefore differs from whole-file extraction by ``(stream reference - file reference) / 20`` per frame,
most at the start of a stream; with the file's reference it matches.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import soxr

from motioncraft_speech.features import (
    _ENERGY_UNIT_DB,
    _FLOOR_DB,
    _LOUD_PERCENTILE,
    _ONSET_UNIT_DB,
    _START_FRAMES,
    FEATURE_DIM,
    HOP_LENGTH,
    SAMPLE_RATE,
    _frame_features,
)

#: frames of samples kept before the first frame still to compute: its window reaches one frame back and
#: the flux compares against the frame before
_CONTEXT_FRAMES = 2
#: default span of the running loud-speech level
LOUDNESS_SECONDS = 600.0


class SpeechFeatureStream:
    """Incremental :func:`~motioncraft_speech.features.extract_features` for mono float32 chunks at ``sample_rate``."""

    feature_dim = FEATURE_DIM

    def __init__(
        self, sample_rate: int, *, loudness_seconds: float = LOUDNESS_SECONDS, reference_db: float | None = None
    ):
        self.sample_rate = int(sample_rate)
        self.reference_db = reference_db
        rate = SAMPLE_RATE / HOP_LENGTH
        self._resampler = (
            None
            if self.sample_rate == SAMPLE_RATE
            else soxr.ResampleStream(self.sample_rate, SAMPLE_RATE, 1, "float32", "HQ")
        )
        pad = _CONTEXT_FRAMES * HOP_LENGTH
        self._buffer = np.zeros(pad, np.float32)  # zeros before the signal, as in whole-file extraction
        self._buffer_start = -pad  # analysis-rate index of _buffer[0]
        self._received = 0  # input samples
        self._final = 0  # frames returned as final
        self._energies: deque[float] = deque(maxlen=max(1, round(loudness_seconds * rate)))
        self._finished = False

    # -- the stream -------------------------------------------------------------------------
    def push(self, samples: np.ndarray) -> np.ndarray:
        """Add mono float32 ``samples``; return the features ``(n, 2)`` of the frames now final."""
        self._received += len(samples)
        block = samples if self._resampler is None else self._resampler.resample_chunk(samples)
        self._buffer = np.concatenate([self._buffer, np.asarray(block, np.float32)])
        ready = (self._buffer_start + len(self._buffer)) // HOP_LENGTH  # frames whose window has arrived
        return self._emit(ready, final=True)

    def pending(self) -> np.ndarray:
        """Provisional features of the frames after the final ones that the audio received so far spans."""
        return self._emit(self._spanned(), final=False)

    def finish(self) -> np.ndarray:
        """The last frames, with zeros past the signal's end (as whole-file extraction pads a file's end)."""
        if not self._finished and self._resampler is not None:
            tail = self._resampler.resample_chunk(np.zeros(0, np.float32), last=True)
            self._buffer = np.concatenate([self._buffer, tail.astype(np.float32)])
        self._finished = True
        total = self._buffer_start + len(self._buffer)
        return self._emit((total + HOP_LENGTH // 2) // HOP_LENGTH, final=True)

    @property
    def frames_done(self) -> int:
        """Frames returned as final so far."""
        return self._final

    @property
    def buffered_samples(self) -> int:
        """Analysis-rate samples held (bounded: the context plus at most one pushed chunk)."""
        return len(self._buffer)

    # -- internals ---------------------------------------------------------------------------
    def _spanned(self) -> int:
        """Frames the input received so far spans: ``round(seconds * 30)``, as for a file of that length."""
        analysis_samples = self._received * SAMPLE_RATE // self.sample_rate
        return (analysis_samples + HOP_LENGTH // 2) // HOP_LENGTH

    def _emit(self, end: int, *, final: bool) -> np.ndarray:
        start = self._final
        if end <= start:
            return np.zeros((0, FEATURE_DIM), np.float32)
        lo = (start - _CONTEXT_FRAMES) * HOP_LENGTH - self._buffer_start
        hi = end * HOP_LENGTH - self._buffer_start
        samples = self._buffer[lo:hi]
        if len(samples) < hi - lo:  # past the samples received: the zeros of a signal's end
            samples = np.concatenate([samples, np.zeros(hi - lo - len(samples), np.float32)])
        energy, flux = _frame_features(samples)
        keep = slice(_CONTEXT_FRAMES, _CONTEXT_FRAMES + end - start)
        energy, flux = energy[keep], flux[keep].copy()
        first = np.arange(start, end) < _START_FRAMES
        flux[first] = 0.0
        if final:
            self._energies.extend(energy.tolist())
            self._final = end
            cut = (end - _CONTEXT_FRAMES) * HOP_LENGTH - self._buffer_start
            self._buffer, self._buffer_start = self._buffer[cut:], self._buffer_start + cut
        loud = self._loudness(energy)
        relative = np.maximum(energy - loud, _FLOOR_DB) / _ENERGY_UNIT_DB
        return np.stack([relative, flux / _ONSET_UNIT_DB], axis=1).astype(np.float32)

    def _loudness(self, energy: np.ndarray) -> float:
        if self.reference_db is not None:
            return float(self.reference_db)
        seen = np.fromiter(self._energies, np.float64, len(self._energies)) if self._energies else energy
        return float(np.percentile(seen, _LOUD_PERCENTILE))
