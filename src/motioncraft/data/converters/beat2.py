"""``motioncraft data build beat2``: BEAT2 speech, SMPL-X + FLAME motion and transcripts (MC-Bench S2G).

The source copy (``--src``) is the BEAT2 release folder (one language, e.g. ``beat_english_v2.0.0``)::

    SRC/
      smplxflame_30/<id>.npz      poses (N,165), trans, betas (300,), expressions (N,100), 30 fps
      wave16k/<id>.wav            the speech
      textgrid/<id>.TextGrid      Praat TextGrid with a "words" tier
      train_test_split.csv        id,type with type train | val | test | additional

Each sequence id of the split file becomes one sequence of the same split; ``additional`` rows (extra
training data in EMAGE) are used as train only with ``--include-additional``. ``--speakers 2,4`` keeps the
given speaker ids (the number before the first ``_`` of an id; EMAGE trains on speaker 2 only).

**Motion** is read by :func:`motioncraft.motion.smplx_io.load_motion` (BEAT2 convention: the first 50 of the
100 FLAME expression coefficients fill the expression slot, the jaw its slot; the face-shape slot is absent).

**Betas.** The MotionCraft authors zeroed BEAT2's body shapes (their BEAT2 statistics are constant on the
betas, 312:322). We do the same so our statistics have the same constant values: betas are stored as the
neutral 0 and marked absent (masked out of the loss), and the speaker's first 10 betas are kept in the
sequence meta (``betas``) for rendering. ``--keep-betas`` stores them as data instead. Our constant values
then differ from the authors' only by the expression-slot decision (docs/design.md §2): our face-shape slot
209:309 is constant and 159:209 varies, where theirs is the other way round.

**Speech features** come from the wav through the installed ``speech`` modality plugin, at its feature rate,
and are cut to the motion's time span (both start at t = 0). Audio that is shorter than its motion by up to
:data:`~motioncraft.data.converters.common.AUDIO_SHORTFALL_TOLERANCE_S` (0.5 s) crops the motion to the
audio (recorded in meta as ``cropped_frames``); by more, the build stops with an error naming both
durations. **Caption**: "A person is giving a speech, and the content is <the words tier>." The raw audio is
copied into the dataset only with ``--copy-audio``.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from motioncraft.audio.load import audio_duration
from motioncraft.data.converters.common import (
    AUDIO_SHORTFALL_TOLERANCE_S,
    Report,
    Required,
    align_to_audio,
    log,
    require_all,
    write_report,
)
from motioncraft.data.converters.textgrid import read_words, transcript
from motioncraft.data.progress import progress_iter
from motioncraft.data.store import DatasetWriter
from motioncraft.errors import ConfigError, InputFileError
from motioncraft.motion.layout import FPS, SLICES
from motioncraft.motion.motion import Motion
from motioncraft.motion.smplx_io import load_motion

NAME = "beat2"
LICENCE = "BEAT2: CC BY-NC 4.0 (Liu et al., EMAGE, CVPR 2024)"
MODALITY = "speech"
SPLIT_CSV = "train_test_split.csv"
MOTION_DIR, AUDIO_DIR, TEXTGRID_DIR = "smplxflame_30", "wave16k", "textgrid"
CAPTION_PREFIX = "A person is giving a speech, and the content is"
CAPTION_NO_WORDS = "A person is giving a speech."
#: BEAT2 split types -> MC-Bench split (None: skipped unless ``include_additional``).
SPLIT_TYPES: MappingProxyType[str, str | None] = MappingProxyType(
    {"train": "train", "val": "val", "test": "test", "additional": None}
)
LAYOUT_HINT = f"{MOTION_DIR}/<id>.npz, {AUDIO_DIR}/<id>.wav, {TEXTGRID_DIR}/<id>.TextGrid, {SPLIT_CSV}"


@dataclass(frozen=True)
class Entry:
    """One row of ``train_test_split.csv`` with its three files."""

    id: str
    split: str
    motion: Path
    audio: Path
    textgrid: Path

    @property
    def speaker(self) -> str:
        return self.id.split("_", 1)[0]


def caption_for(words: str) -> str:
    """The pseudo-caption of a speech clip with transcript ``words``."""
    words = " ".join(words.split())
    return f"{CAPTION_PREFIX} {words}." if words else CAPTION_NO_WORDS


def read_split(path: str | Path, *, include_additional: bool = False) -> dict[str, str]:
    """``id -> split`` from BEAT2's ``train_test_split.csv`` (``additional`` -> train when included)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(f"cannot be read as UTF-8 text ({exc})", path=path) from None
    reader = csv.DictReader(text.splitlines())
    if not {"id", "type"} <= set(reader.fieldnames or []):
        raise InputFileError(f"must have columns id,type; header is {reader.fieldnames}", path=path)
    out: dict[str, str] = {}
    for n, rec in enumerate(reader, start=2):
        seq_id, kind = (rec["id"] or "").strip(), (rec["type"] or "").strip().lower()
        if not seq_id:
            raise InputFileError(f"line {n}: empty id", path=path)
        if kind not in SPLIT_TYPES:
            raise InputFileError(f"line {n}: unknown type {kind!r}; expected {', '.join(SPLIT_TYPES)}", path=path)
        split = SPLIT_TYPES[kind] or ("train" if include_additional else None)
        if split is not None:
            out[seq_id] = split
    return out


def _entries(src: Path, splits: Mapping[str, str], speakers: set[str]) -> list[Entry]:
    entries = [
        Entry(
            i,
            split,
            src / MOTION_DIR / f"{i}.npz",
            src / AUDIO_DIR / f"{i}.wav",
            src / TEXTGRID_DIR / f"{i}.TextGrid",
        )
        for i, split in sorted(splits.items())
    ]
    if speakers:
        entries = [e for e in entries if e.speaker in speakers]
    return entries


def convert(
    entry: Entry, *, keep_betas: bool = False, tolerance_s: float = AUDIO_SHORTFALL_TOLERANCE_S
) -> dict[str, Any]:
    """Keyword arguments of :meth:`DatasetWriter.add` for one BEAT2 sequence (motion, features, caption, meta)."""
    from motioncraft.plugins.registry import get_modality

    motion = load_motion(entry.motion, convention="beat2")
    if motion.fps != FPS:
        motion = motion.resample(FPS)
    spec = get_modality(MODALITY)
    feats = np.asarray(spec.extract(entry.audio), dtype=np.float32)
    align = align_to_audio(
        motion.num_frames,
        feats.shape[0],
        float(spec.feature_rate),
        audio_duration(entry.audio),
        audio_path=entry.audio,
        motion_path=entry.motion,
        tolerance_s=tolerance_s,
    )
    data = motion.data[: align.motion_frames].numpy().copy()
    assert motion.present is not None  # Motion.__post_init__ turns None into the all-present mask
    present = motion.present.numpy().copy()
    betas = data[0, SLICES["betas"]].astype(float)
    if not keep_betas:
        present[SLICES["betas"]] = False
    words = transcript(read_words(entry.textgrid))
    meta = {
        "source": str(entry.motion),
        "audio_source": str(entry.audio),
        "speaker": entry.speaker,
        "betas": [round(float(b), 6) for b in betas],
        **_text_meta(motion),
        **align.meta,
    }
    return {
        "seq_id": entry.id,
        "motion": data,
        "present": present,
        "split": entry.split,
        "captions": [caption_for(words)],
        "features": {MODALITY: feats[: align.feature_frames]},
        "meta": meta,
    }


def _text_meta(motion: Motion) -> dict[str, str]:
    return {k: str(v) for k, v in motion.meta.items() if k in ("gender", "model")}


def build(
    out_dir: str | Path,
    *,
    src: str | Path,
    include_additional: bool = False,
    speakers: str = "",
    keep_betas: bool = False,
    copy_audio: bool = False,
    overwrite: bool = False,
    progress: bool = True,
) -> Path:
    """Build the BEAT2 dataset from ``src`` (layout in the module docstring); returns the dataset folder.

    ``speakers`` is a comma-separated list of speaker ids to keep (empty: all). Interrupted builds resume.
    """
    from motioncraft.plugins.registry import get_modality

    src = Path(src)
    require_all(
        [Required(src / SPLIT_CSV), *(Required(src / d, "folder") for d in (MOTION_DIR, AUDIO_DIR, TEXTGRID_DIR))],
        dataset="BEAT2",
        root=src,
        layout_hint=LAYOUT_HINT,
    )
    wanted = {s.strip() for s in speakers.split(",") if s.strip()}
    splits = read_split(src / SPLIT_CSV, include_additional=include_additional)
    entries = _entries(src, splits, wanted)
    if not entries:
        what = f" for speakers {', '.join(sorted(wanted))}" if wanted else ""
        raise ConfigError(f"{src / SPLIT_CSV}: no sequences selected{what}")
    require_all(
        [Required(p) for e in entries for p in (e.motion, e.audio, e.textgrid)],
        dataset="BEAT2",
        root=src,
        layout_hint=LAYOUT_HINT,
    )
    rate = float(get_modality(MODALITY).feature_rate)
    report = Report()
    report.count("selected", n=len(entries))
    params = {
        "src": str(src.resolve()),
        "include_additional": include_additional,
        "speakers": sorted(wanted),
        "keep_betas": keep_betas,
        "copy_audio": copy_audio,
    }
    with DatasetWriter(
        out_dir,
        name=NAME,
        licence=LICENCE,
        sources=[src],
        overwrite=overwrite,
        params=params,
        modalities={MODALITY: rate},
        description="BEAT2 co-speech whole-body motion with speech features and transcripts (MC-Bench S2G)",
    ) as writer:
        for entry in progress_iter(entries, len(entries), "BEAT2 sequences", enabled=progress):
            if writer.has(entry.id):
                continue
            item = convert(entry, keep_betas=keep_betas)
            if "cropped_frames" in item["meta"]:
                report.count("cropped_to_audio", entry.id)
                log.info("BEAT2 %s: motion cropped by %d frames to its audio", entry.id, item["meta"]["cropped_frames"])
            writer.add(**item, audio=entry.audio if copy_audio else None)
    write_report(writer.path, report)
    return writer.path
