"""Build the synthetic benchmark dataset (``motioncraft data build synth``).

Three kinds of sequences, each deterministic from ``(seed, kind, index)`` so that a resumed or partial build
produces the same arrays: text clips (one or two actions, three captions), speech sequences (speech audio,
co-speech motion, the paper's speech pseudo-caption) and music sequences (music audio, a dance, the paper's
dance pseudo-caption). Speech and music features are extracted by the installed modality plugins.
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from motioncraft.data.synth.actions import ACTION_NAMES, followers, make_clip
from motioncraft.data.synth.audio import (
    GENRES,
    MUSIC_SR,
    SPEECH_SR,
    frame_energy,
    music_score,
    speech_script,
    synth_music,
    synth_speech,
)
from motioncraft.data.synth.body import RestSkeleton, rest_skeleton
from motioncraft.data.synth.captions import clip_captions, dance_caption, speech_caption
from motioncraft.data.synth.dance import STYLES, dance_tracks, settle_on_beats, song_title
from motioncraft.data.synth.gestures import SpeakerStyle, gesture_tracks
from motioncraft.data.synth.tracks import present_mask, to_frames_batch
from motioncraft.motion.layout import FPS

log = logging.getLogger(__name__)

DEFAULT_TEXT = 1000
DEFAULT_SPEECH = 60
DEFAULT_MUSIC = 60
NAME = "synth"
LICENCE = "CC0-1.0 (procedurally generated)"
DESCRIPTION = (
    "MotionCraft synthetic benchmark: procedurally generated whole-body SMPL-X motion with captions, "
    "speech and music. For quick starts and tests; NOT a substitute for MC-Bench."
)
#: Splits of consecutive repetitions of an action, speaker slot or genre: 80 % train, 10 % val, 10 % test,
#: with train first and the held-out splits early so that small builds still cover every split.
SPLIT_CYCLE = ("train", "test", "val", "train", "train", "train", "train", "train", "train", "train")
#: A few SMPL-X body shapes (betas); a sequence keeps one throughout.
BODY_SHAPES: tuple[tuple[float, ...], ...] = (
    (0.0,) * 10,
    (1.2, 0.4) + (0.0,) * 8,
    (-1.0, -0.3, 0.2) + (0.0,) * 7,
    (0.5, 1.5, -0.4) + (0.0,) * 7,
    (-0.4, -1.2, 0.0, 0.3) + (0.0,) * 6,
    (2.0, -0.5) + (0.0,) * 8,
    (-1.8, 0.8) + (0.0,) * 8,
    (0.3, -0.2, 0.8, -0.5) + (0.0,) * 6,
)
NUM_SPEAKERS = 6
#: The action of text clip ``i`` is ``TEXT_ACTION_CYCLE[i % len(TEXT_ACTION_CYCLE)]``: every action once and
#: walking three times more, walking being the commonest action of real text-motion corpora (HumanML3D,
#: BABEL). With a walk one action in 26, and forward one of its four directions, 15 training clips walked
#: forward: too few for the quick start's model to walk on "walks forward … and waves"
#: (benchmarks/RESULTS.md, "More walks, and the root's share of the loss").
TEXT_ACTION_CYCLE: tuple[str, ...] = ACTION_NAMES + ("walk",) * 3
TEXT_PAIR_EVERY = 4  # every 4th repetition of an action is followed by a second action
SPEECH_SECONDS = (10.0, 18.0)
MUSIC_SECONDS = (10.0, 18.0)
_KIND_CODE = MappingProxyType({"text": 1, "speech": 2, "music": 3, "speaker": 4})
_BATCH = 64


@dataclass(frozen=True)
class SynthSequence:
    """One generated sequence, ready for :meth:`DatasetWriter.add`."""

    id: str
    kind: str
    split: str
    motion: np.ndarray  # (F, 322) float32
    captions: tuple[str, ...]
    audio: tuple[np.ndarray, int] | None = None
    meta: dict[str, Any] = field(default_factory=dict)


def _rng(seed: int, kind: str, index: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), _KIND_CODE[kind], int(index)])


def text_id(index: int) -> str:
    return f"text_{index:05d}"


def speech_id(index: int) -> str:
    return f"speech_{index:04d}"


def music_id(index: int) -> str:
    return f"music_{index:04d}"


def text_split(index: int) -> str:
    """The split of text clip ``index``: repetitions of :data:`TEXT_ACTION_CYCLE` cycle through :data:`SPLIT_CYCLE`."""
    return SPLIT_CYCLE[(index // len(TEXT_ACTION_CYCLE)) % len(SPLIT_CYCLE)]


def skeletons() -> tuple[RestSkeleton, ...]:
    """The rest skeleton of every body shape in :data:`BODY_SHAPES`."""
    return tuple(rest_skeleton(np.array(b)) for b in BODY_SHAPES)


# ------------------------------------------------------------------------------------------------ text
def text_sequences(indices: Sequence[int], seed: int, bodies: Sequence[RestSkeleton]) -> list[SynthSequence]:
    """Text clips ``indices`` (converted to frames together, which is much faster than one by one)."""
    clips = []
    for i in indices:
        rng = _rng(seed, "text", i)
        action = TEXT_ACTION_CYCLE[i % len(TEXT_ACTION_CYCLE)]
        rep = i // len(TEXT_ACTION_CYCLE)
        second = None
        if rep % TEXT_PAIR_EVERY == TEXT_PAIR_EVERY - 1:
            options = followers(action)
            second = options[int(rng.integers(len(options)))]
        clip = make_clip(rng, action, second=second)
        shape = int(rng.integers(len(bodies)))
        clips.append((i, clip, shape, clip_captions(clip.steps, rng)))
    frames = to_frames_batch([(c.tracks, c.num_frames, bodies[s]) for _, c, s, _ in clips])
    return [
        SynthSequence(
            id=text_id(i),
            kind="text",
            split=text_split(i),
            motion=f,
            captions=tuple(caps),
            meta={"kind": "text", "actions": [s.as_dict() for s in clip.steps], "body_shape": shape},
        )
        for (i, clip, shape, caps), f in zip(clips, frames, strict=True)
    ]


# ------------------------------------------------------------------------------------------------ speech
def _speaker(seed: int, slot: int) -> tuple[SpeakerStyle, float, float, int]:
    rng = _rng(seed, "speaker", slot)
    style = SpeakerStyle.sample(rng)
    return style, float(rng.uniform(95.0, 210.0)), float(rng.uniform(4.0, 6.0)), int(rng.integers(len(BODY_SHAPES)))


def speech_sequences(indices: Sequence[int], seed: int, bodies: Sequence[RestSkeleton]) -> list[SynthSequence]:
    """Speech sequences ``indices``: audio at 16 kHz and the co-speech motion following it."""
    made = []
    for j in indices:
        rng = _rng(seed, "speech", j)
        slot = j % NUM_SPEAKERS
        style, pitch, rate, shape = _speaker(seed, slot)
        n = int(round(rng.uniform(*SPEECH_SECONDS) * FPS))
        script = speech_script(rng, n / FPS, pitch=pitch, rate=rate)
        samples = synth_speech(script, rng, SPEECH_SR)
        energy = frame_energy(samples, SPEECH_SR, n, FPS)
        tracks, strokes = gesture_tracks(script, energy, style, rng)
        meta = {
            "kind": "speech",
            "speaker": slot,
            "handedness": style.handedness,
            "transcript": script.transcript,
            "stroke_times": np.round(strokes, 4).tolist(),
            "stressed_onsets": np.round(script.stressed_onsets, 4).tolist(),
            "body_shape": shape,
        }
        made.append((j, n, tracks, shape, samples, script.transcript, meta))
    frames = to_frames_batch([(tr, n, bodies[s]) for _, n, tr, s, _, _, _ in made])
    return [
        SynthSequence(
            id=speech_id(j),
            kind="speech",
            split=SPLIT_CYCLE[(j // NUM_SPEAKERS) % len(SPLIT_CYCLE)],
            motion=f,
            captions=(speech_caption(text),),
            audio=(samples, SPEECH_SR),
            meta=meta,
        )
        for (j, _, _, _, samples, text, meta), f in zip(made, frames, strict=True)
    ]


# ------------------------------------------------------------------------------------------------ music
def music_sequences(indices: Sequence[int], seed: int, bodies: Sequence[RestSkeleton]) -> list[SynthSequence]:
    """Music sequences ``indices``: music at 15,360 Hz and a dance whose hits fall on its beats."""
    made = []
    for j in indices:
        rng = _rng(seed, "music", j)
        genre = GENRES[j % len(GENRES)]
        n = int(round(rng.uniform(*MUSIC_SECONDS) * FPS))
        score = music_score(genre, rng, n / FPS)
        samples = synth_music(score, rng, MUSIC_SR)
        tracks, moves = dance_tracks(score, rng, n)
        style = str(rng.choice(STYLES[genre]))
        song = song_title(rng)
        shape = int(rng.integers(len(bodies)))
        meta = {
            "kind": "music",
            "genre": genre,
            "style": style,
            "song": song,
            "bpm": round(score.bpm, 3),
            "beat_times": np.round(score.beats, 4).tolist(),
            "moves": moves,
            "body_shape": shape,
        }
        made.append((j, n, tracks, shape, samples, score, dance_caption(genre, style, song), meta))
    frames = to_frames_batch([(tr, n, bodies[s]) for _, n, tr, s, *_ in made])
    return [
        SynthSequence(
            id=music_id(j),
            kind="music",
            split=SPLIT_CYCLE[(j // len(GENRES)) % len(SPLIT_CYCLE)],
            motion=settle_on_beats(f, score),
            captions=(caption,),
            audio=(samples, MUSIC_SR),
            meta=meta,
        )
        for (j, _, _, _, samples, score, caption, meta), f in zip(made, frames, strict=True)
    ]


_GENERATORS = MappingProxyType({"text": text_sequences, "speech": speech_sequences, "music": music_sequences})
_IDS = MappingProxyType({"text": text_id, "speech": speech_id, "music": music_id})
#: the condition modality whose features each kind of sequence carries
_MODALITY = MappingProxyType({"speech": "speech", "music": "music"})


def generate(
    kind: str, indices: Sequence[int], seed: int = 0, bodies: Sequence[RestSkeleton] | None = None
) -> list[SynthSequence]:
    """Sequences ``indices`` of ``kind`` (``text``, ``speech`` or ``music``) without writing anything."""
    return _GENERATORS[kind](list(indices), seed, skeletons() if bodies is None else bodies)


def build_synth(
    out_dir: str | Path,
    *,
    num_text: int = DEFAULT_TEXT,
    num_speech: int = DEFAULT_SPEECH,
    num_music: int = DEFAULT_MUSIC,
    seed: int = 0,
    overwrite: bool = False,
    progress: bool = True,
) -> Path:
    """Generate the synthetic dataset into ``out_dir`` and return its path.

    Same ``seed`` and sizes give identical arrays; an interrupted build resumes where it stopped.
    Speech and music features come from the installed ``speech`` and ``music`` modality plugins.
    """
    from motioncraft.data.progress import progress_iter
    from motioncraft.data.store import DatasetWriter
    from motioncraft.errors import ConfigError

    counts = {"text": num_text, "speech": num_speech, "music": num_music}
    for kind, count in counts.items():
        if not isinstance(count, int) or isinstance(count, bool) or count < 0:
            raise ConfigError(f"num_{kind} must be a non-negative integer, got {count!r}")
    if sum(counts.values()) == 0:
        raise ConfigError("nothing to build: num_text, num_speech and num_music are all 0")
    extractors = {m: _extractor(m) for kind, m in _MODALITY.items() if counts[kind] > 0}
    # generator /2: the text clips of TEXT_ACTION_CYCLE (more walks); a partial /1 build is discarded, not resumed
    params = {**{f"num_{k}": v for k, v in counts.items()}, "seed": int(seed), "generator": "motioncraft.data.synth/2"}
    bodies = skeletons()
    batches = [
        (kind, list(range(start, min(start + _BATCH, count))))
        for kind, count in counts.items()
        for start in range(0, count, _BATCH)
    ]
    timings = dict.fromkeys(counts, 0.0)
    with (
        _one_torch_thread(),
        DatasetWriter(
            out_dir,
            name=NAME,
            licence=LICENCE,
            sources=[],
            overwrite=overwrite,
            params=params,
            description=DESCRIPTION,
            modalities={m: float(rate) for m, (_, rate) in extractors.items()},
        ) as writer,
    ):
        for kind, indices in progress_iter(batches, description="synthesising", enabled=progress):
            t0 = time.perf_counter()
            todo = [i for i in indices if not writer.has(_IDS[kind](i))]
            for seq in _GENERATORS[kind](todo, seed, bodies) if todo else []:
                features = None
                if kind in _MODALITY:
                    extract, _ = extractors[_MODALITY[kind]]
                    samples, rate = seq.audio  # type: ignore[misc]
                    features = {_MODALITY[kind]: extract(samples, sample_rate=rate)}
                writer.add(
                    seq.id,
                    motion=seq.motion,
                    present=present_mask(),
                    split=seq.split,
                    captions=list(seq.captions),
                    features=features,
                    audio=seq.audio,
                    meta=seq.meta,
                )
            timings[kind] += time.perf_counter() - t0
    log.info("synth dataset %s: %s", out_dir, ", ".join(f"{counts[k]} {k} in {v:.1f} s" for k, v in timings.items()))
    return Path(out_dir)


@contextlib.contextmanager
def _one_torch_thread() -> Iterator[None]:
    """Run torch on one thread meanwhile: the builder's tensors are small, and extra threads only add overhead
    (five times slower on a busy two-core machine). The previous setting is restored afterwards."""
    import torch

    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def _extractor(modality: str) -> tuple[Any, float]:
    from motioncraft.plugins.registry import get_modality

    spec = get_modality(modality)
    return spec.load_extractor(), float(spec.feature_rate)


__all__ = ["DEFAULT_MUSIC", "DEFAULT_SPEECH", "DEFAULT_TEXT", "SynthSequence", "build_synth", "generate"]
