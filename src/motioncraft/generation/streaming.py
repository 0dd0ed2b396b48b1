"""Motion that follows a live signal: audio chunks in, motion chunks out, in bounded memory.

:class:`MotionStream` extracts the modality's features incrementally (the plugin's ``streamer_ref``) and,
whenever the features of a window's new frames are in, samples that window with the previous window's tail
as known frames: the outpainting of ``MotionCraft.generate`` (:mod:`.windows`), one window at a time.

Windows and latency. With a window of ``W`` frames and ``hop`` new frames per window (``overlap = W - hop``
known frames, once ``W`` frames exist), a window is sampled as soon as the audio has reached its last frame:
window ``k`` ends at frame ``(k + 1) * hop`` and reaches back to be ``W`` frames long (the first windows are
shorter while less motion exists). Audio arriving in chunks of ``hop`` frames therefore gets its motion one
window's sampling time after each chunk's end (with ``lookahead="pad"``, below); a frame's motion is out at most ``hop`` frames of audio plus
one sampling time after its audio. A smaller hop lowers that latency and costs more windows per second of
audio (``30 / hop``). ``first="window"`` makes the first window a full ``W`` frames, as ``generate`` cuts
them: the chunks joined are then the frames ``generate`` gives for the same features and seed (at the end,
:meth:`MotionStream.finish`, the last window reaches back to stay ``W`` frames long, as there).

Look-ahead. A feature frame may need audio after it (speech: 33 ms, plus the resampler's delay). With
``lookahead="wait"`` a window waits until its last frame's features are final; with ``"pad"`` it uses the
provisional features of the frames the audio received so far spans (computed as at the signal's end), so
a chunk of audio ending on a frame boundary gives its motion at once. benchmarks/RESULTS.md ("Streaming")
measures both.

Warm-up. The first window of a process pays one-off costs (the text model and libraries loading, first-call
allocations): several times a window's sampling time, which the chunks behind it then queue for.
:meth:`MotionStream.warm_up` pays them before the audio starts, without changing what the stream outputs;
``Pipeline.stream``, ``motioncraft stream`` and the app's live session call it.

Memory: the stream holds the last ``W`` output frames, at most ``W`` + one chunk of feature frames and the
extractor's own bounded context; nothing grows with the stream's length.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Iterator
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torch import Tensor

from motioncraft.errors import ConfigError, InputFileError
from motioncraft.generation.timeline import Segment
from motioncraft.motion.layout import FPS, FRAME_DIM
from motioncraft.motion.motion import Motion

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.generation.pipeline import MotionCraft

#: how a window treats features still waiting for audio after them (see the module docstring)
LOOKAHEAD_MODES = ("wait", "pad")
#: how long the first window is: ``hop`` frames (then windows reach back to ``W``) or a full window of ``W``
FIRST_MODES = ("hop", "window")
#: full scale of integer PCM sample types (int16/int32 samples are divided by it)
PCM_SCALES = {np.dtype(np.int16): 32768.0, np.dtype(np.int32): 2147483648.0}
#: sampling steps per window of a live stream on a model without its own few-step default (generate's DDIM-50 is
#: too slow to keep up with a voice on a CPU; benchmarks/RESULTS.md, "Streaming")
STREAM_STEPS = 10


def stream_steps(pipeline: MotionCraft, sampler: str | None = None, steps: int | None = None) -> int:
    """The steps a stream samples each window with: ``steps``, else a distilled model's own, else :data:`STREAM_STEPS`."""
    from motioncraft.diffusion.samplers import DEFAULT_SAMPLER, DEFAULT_STEPS

    if steps is not None:
        return int(steps)
    if sampler is not None or pipeline.sampling == (DEFAULT_SAMPLER, DEFAULT_STEPS):
        return STREAM_STEPS
    return int(pipeline.sampling[1])


class MotionStream:
    """Push audio chunks, get :class:`~motioncraft.motion.motion.Motion` chunks (30 fps, 322 values) back.

    ``push(samples)`` returns the chunks the new audio completes (often none), ``finish()`` the rest;
    :meth:`run` does both over an iterable. Chunk ``k``'s ``meta["stream_start"]`` is its first frame's index
    in the whole stream; the chunks joined are one continuous motion in world space.
    """

    def __init__(
        self,
        pipeline: MotionCraft,
        *,
        sample_rate: int,
        modality: str | None = None,
        text: str | None = None,
        seed: int = 0,
        steps: int | None = None,
        sampler: str | None = None,
        guidance: Any = None,
        guidance_form: str | None = None,
        scales: Any = None,
        window: int | None = None,
        hop: int | None = None,
        overlap: int | None = None,
        lookahead: str = "wait",
        first: str = "hop",
        precision: str = "fp32",
        extractor: Any = None,
    ):
        if isinstance(sample_rate, bool) or not isinstance(sample_rate, int | np.integer) or sample_rate <= 0:
            raise ConfigError(
                f"sample_rate must be a positive integer number of samples per second, got {sample_rate!r}"
            )
        if lookahead not in LOOKAHEAD_MODES:
            raise ConfigError(f"unknown lookahead {lookahead!r}; expected one of {', '.join(LOOKAHEAD_MODES)}")
        if first not in FIRST_MODES:
            raise ConfigError(f"unknown first {first!r}; expected one of {', '.join(FIRST_MODES)}")
        registry = pipeline.registry or _discover()
        if modality is None:
            modality = _streamable_branch(pipeline, registry)
        if modality not in pipeline.branches:
            have = ", ".join(pipeline.branches) or "none"
            raise ConfigError(f"no {modality} branch is loaded (loaded branches: {have}); pass it with --branch")
        self.pipeline, self.modality, self.text = pipeline, modality, text
        self.sample_rate, self.lookahead = int(sample_rate), lookahead
        sampler, steps = pipeline.resolve_sampling(sampler, steps)
        self.seed, self.steps, self.sampler, self.precision = int(seed), int(steps), sampler, precision
        self.guidance, self.scales = guidance, scales
        self.guidance_form = pipeline._guidance_form(guidance_form)
        if window is None:  # the branch's training window, as generate picks it
            window = pipeline.branch_windows.get(modality, pipeline.max_frames)
        self.window = pipeline._window_size(window, {})
        self.overlap = _overlap(self.window, hop, overlap)
        self.hop = self.window - self.overlap
        self.first = first
        self._first = self.hop if first == "hop" else self.window
        self._autocast = pipeline._autocast(precision)
        self._drive = pipeline._sampler(sampler, self.steps)
        self._generator = torch.Generator(device=pipeline.device).manual_seed(self.seed)
        spec = registry.get(modality)
        self.feature_rate = float(spec.feature_rate)
        self._streamer_class = cls = spec.load_streamer_class()
        if extractor is None:
            if cls is None:
                raise ConfigError(f"the {modality} plugin cannot be streamed (its spec names no streamer_ref)")
            extractor = cls(self.sample_rate)
        self.extractor = extractor
        self._features = np.zeros((0, int(spec.feature_dim)), np.float32)  # final feature frames from _feat_start
        self._feat_start = 0
        self._tail = torch.zeros(0, FRAME_DIM, device=pipeline.device)  # the last output frames (world space)
        self._done = 0  # motion frames output so far
        self._received = 0  # input samples so far
        self._finished = False

    # -- the stream -------------------------------------------------------------------------
    def warm_up(self) -> float:
        """Pay the first window's one-off costs now, before any audio; returns the seconds it took.

        Features come from a fresh extractor of the plugin's streamer class fed a second of silence, and one window of each size the
        stream samples (the first, then full windows with known frames) is sampled with its own generator and
        discarded: the stream's state, its random numbers and so its output are unchanged.
        """
        if self._done or self._received:
            raise ConfigError("warm_up() must come before the first audio chunk")
        began = time.perf_counter()
        if self._streamer_class is not None:  # a fresh extractor: the stream's own may hold unpicklable state
            extractor = self._streamer_class(self.sample_rate)
            extractor.push(np.zeros(self.sample_rate, np.float32))
            if self.lookahead == "pad":
                extractor.pending()
        pipe, dim = self.pipeline, self._features.shape[1]
        generator = torch.Generator(device=pipe.device).manual_seed(self.seed)
        for length, known in sorted({(self._first, 0), (self.window, self.window - self.hop)}):
            count = max(1, round(length * self.feature_rate / FPS))
            conds = {
                self.modality: (
                    torch.zeros(1, count, dim, device=pipe.device),
                    torch.ones(1, count, dtype=torch.bool, device=pipe.device),
                )
            }
            # zeros as the known frames: the rest pose at the origin
            self._sample_window(generator, length, torch.zeros(known, FRAME_DIM, device=pipe.device), conds)
        return time.perf_counter() - began

    def push(self, samples: Any) -> list[Motion]:
        """Add a chunk of mono samples (float in [-1, 1] or int16/int32 PCM); return the motion chunks it completes."""
        if self._finished:
            raise ConfigError("the stream is finished; start a new one")
        chunk = self._check(samples)
        self._received += len(chunk)
        self._add_features(self.extractor.push(chunk))
        return self._sample_ready(final=False)

    def finish(self) -> list[Motion]:
        """End the stream: the motion for the audio not yet covered (the last window reaches back to ``W``)."""
        if self._finished:
            return []
        self._finished = True
        if self._received == 0:
            raise InputFileError("the audio stream is empty (no samples arrived)", path="<audio stream>")
        self._add_features(self.extractor.finish())
        return self._sample_ready(final=True)

    def run(self, chunks: Iterable[Any]) -> Iterator[Motion]:
        """Every motion chunk of ``chunks`` (an iterable of sample arrays), as soon as it is ready."""
        for samples in chunks:
            yield from self.push(samples)
        yield from self.finish()

    @property
    def frames_out(self) -> int:
        """Motion frames output so far."""
        return self._done

    def state_sizes(self) -> dict[str, int]:
        """Sizes of what the stream holds (bounded; the tests check that they do not grow)."""
        sizes = {"tail_frames": int(self._tail.shape[0]), "feature_frames": int(self._features.shape[0])}
        buffered = getattr(self.extractor, "buffered_samples", None)
        if buffered is not None:
            sizes["extractor_samples"] = int(buffered)
        return sizes

    # -- internals ---------------------------------------------------------------------------
    def _check(self, samples: Any) -> np.ndarray:
        where = f"audio chunk at {self._received / self.sample_rate:.3f} s"
        array = np.asarray(samples)
        if array.ndim != 1:
            raise InputFileError(
                f"must be mono, a 1-D array of samples, got shape {array.shape} (downmix stereo first)", path=where
            )
        if array.dtype in PCM_SCALES:
            return (array.astype(np.float32) / PCM_SCALES[array.dtype]).astype(np.float32)
        if array.dtype.kind != "f":
            raise InputFileError(f"has samples of type {array.dtype}; expected float or int16/int32 PCM", path=where)
        array = array.astype(np.float32, copy=False)
        if not np.isfinite(array).all():
            first = int(np.flatnonzero(~np.isfinite(array))[0])
            raise InputFileError(
                f"contains NaN or infinite samples (first at {(self._received + first) / self.sample_rate:.3f} s)",
                path="<audio stream>",
            )
        return array

    def _add_features(self, new: np.ndarray) -> None:
        if len(new):
            self._features = np.concatenate([self._features, np.asarray(new, np.float32)])
        # keep what a later window can still read: from W frames before the next new frame
        keep_from = math.floor(max(0, self._done - self.window) * self.feature_rate / FPS)
        if keep_from > self._feat_start:
            self._features = self._features[keep_from - self._feat_start :]
            self._feat_start = keep_from

    def _available_frames(self, final: bool) -> tuple[int, np.ndarray]:
        """Motion frames whose features are in, and the features (final, then provisional with ``pad``)."""
        features = self._features
        if not final and self.lookahead == "pad":
            pending = self.extractor.pending()
            if len(pending):
                features = np.concatenate([features, pending])
        have = self._feat_start + features.shape[0]
        return math.floor(have * FPS / self.feature_rate + 1e-9), features

    def _sample_ready(self, *, final: bool) -> list[Motion]:
        out: list[Motion] = []
        have, features = self._available_frames(final)
        total = have if final else None
        while True:
            window = self._next_window(have, total)
            if window is None:
                break
            start, end = window
            out.append(self._sample(start, end, features))
        self._add_features(np.zeros((0, self._features.shape[1]), np.float32))
        return out

    def _next_window(self, have: int, total: int | None) -> tuple[int, int] | None:
        """``(start, end)`` of the next window: ``hop`` new frames (the first: ``hop`` or ``W``), ``W`` long."""
        done = self._done
        end = done + (self._first if done == 0 else self.hop)
        if total is not None:  # the end: what is left
            if done >= total:
                return None
            end = min(end, total)
        elif end > have:
            return None
        return (max(0, end - self.window) if done else 0), end

    def _sample(self, start: int, end: int, features: np.ndarray) -> Motion:
        pipe = self.pipeline
        known = self._done - start
        lo = round(start * self.feature_rate / FPS) - self._feat_start
        hi = round(end * self.feature_rate / FPS) - self._feat_start
        count = max(1, hi - lo)
        feats = torch.zeros(1, count, features.shape[1])
        mask = torch.zeros(1, count, dtype=torch.bool)
        have = torch.from_numpy(features[max(0, lo) : hi])
        feats[0, : have.shape[0]] = have
        mask[0, : have.shape[0]] = True
        conds = {self.modality: (feats.to(pipe.device), mask.to(pipe.device))}
        tail = self._tail[self._tail.shape[0] - known :] if known else self._tail[:0]
        began = time.perf_counter()
        x = self._sample_window(self._generator, end - start, tail, conds)
        new = x[known : end - start]
        self._tail = torch.cat([self._tail, new])[-self.window :]
        motion = pipe._to_motion(
            new,
            [Segment(self.text, 0.0, math.inf)],
            {},
            seed=self.seed,
            steps=self.steps,
            sampler=self.sampler,
            precision=self.precision,
            guidance_form=self.guidance_form,
        )
        motion.meta.update(
            source="motioncraft.stream",
            stream_start=int(self._done),
            window_start=int(start),
            compute_seconds=float(time.perf_counter() - began),
        )
        self._done = end
        return motion

    def _sample_window(
        self, generator: torch.Generator, length: int, known: Tensor, conds: dict[str, tuple[Tensor, Tensor]]
    ) -> Tensor:
        """One window ``(length, 322)`` in world space whose first ``len(known)`` frames are ``known``."""
        return self.pipeline._sample_windows(
            self._drive,
            generator,
            [self.text],
            [length],
            [known],
            conds,
            guidance=self.guidance,
            guidance_form=self.guidance_form,
            scales=self.scales,
            autocast=self._autocast,
            progress=None,
        )[0]


def _overlap(window: int, hop: int | None, overlap: int | None) -> int:
    if hop is not None and overlap is not None:
        raise ConfigError("give hop or overlap, not both (hop = window - overlap)")
    if hop is not None:
        if isinstance(hop, bool) or not isinstance(hop, int) or not 1 <= hop <= window:
            raise ConfigError(f"hop must be between 1 and the window ({window} frames), got {hop!r}")
        return window - hop
    overlap = window // 4 if overlap is None else overlap
    if isinstance(overlap, bool) or not isinstance(overlap, int) or not 0 <= overlap < window:
        raise ConfigError(f"overlap must be between 0 and the window - 1 ({window - 1} frames), got {overlap!r}")
    return overlap


def _discover() -> Any:
    from motioncraft.plugins.registry import Registry

    return Registry.discover()


def streamable_branches(pipeline: MotionCraft, registry: Any = None) -> list[str]:
    """The loaded branches whose plugin names a streamer (a plugin that fails to load is left out)."""
    from motioncraft.errors import PluginError

    registry = registry or pipeline.registry or _discover()
    names = []
    for name in pipeline.branches:
        try:
            if registry.get(name).streamer_ref:
                names.append(name)
        except PluginError:
            continue
    return names


def _streamable_branch(pipeline: MotionCraft, registry: Any) -> str:
    """The one loaded branch whose plugin names a streamer (``modality=None``)."""
    names = streamable_branches(pipeline, registry)
    if len(names) == 1:
        return names[0]
    if not names:
        have = ", ".join(pipeline.branches) or "none"
        raise ConfigError(
            f"no loaded branch can be streamed (loaded branches: {have}); pass one whose plugin has a streamer"
        )
    raise ConfigError(f"several loaded branches can be streamed ({', '.join(names)}); choose one with modality=")
