"""The on-disk dataset format every MotionCraft command reads: its file names, records and layout.

A dataset is a folder built once by ``motioncraft data build`` (see :mod:`motioncraft.data.builders`) and
read by every recipe; windows are cut at load time (:mod:`motioncraft.data.windows`). Format version 1::

    DIR/
      manifest.json    written LAST; a folder without a valid manifest is an incomplete dataset and never loads.
                       format ("motioncraft-dataset"), format_version, name, description, licences [..],
                       sources [..], created (UTC ISO 8601), library_version, fps (30), frame_dim (322),
                       num_sequences, total_frames, counts {train|val|test|total: {sequences, frames, seconds}},
                       modalities {name: {feature_dim, rate, total_frames}}, params {builder parameters},
                       stats {split, std_floor, num_frames}
      motion.npy       (total_frames, 322) float32: every sequence's frames (MC-Bench layout, 30 fps),
                       concatenated in sequence order; read with mmap_mode="r"
      present.npy      (num_sequences, 322) bool: which values of a sequence are real data; absent values hold
                       the neutral value 0 and are masked out of losses and metrics
      sequences.jsonl  one JSON object a line, in storage order (sorted by id):
                       {"id", "split" (train|val|test), "offset", "num_frames", "captions": [..],
                        "features": {modality: {"offset", "num_frames"}}, "audio": relative path | null, "meta": {..}}
                       offsets are cumulative: sequence k starts where sequence k-1 ends (per modality for features)
      features/<modality>.npy  (total_feature_frames, feature_dim) float32, concatenated like motion.npy;
                       a sequence's features span the same time as its motion at the modality's rate
      stats.npz        mean, std (floored), var, count (322,) over the train split's present values, num_frames,
                       split, std_floor (see :mod:`motioncraft.data.stats`)
      audio/           optional raw audio, one file per sequence (FLAC, WAV or the source file's own format)

Building (:class:`~motioncraft.data.store.writer.DatasetWriter`) happens in a sibling ``DIR.partial/`` where every added sequence is first
written atomically as its own shard, so an interrupted build (exception, Ctrl-C, ``kill -9``) resumes when the
same build is run again: ids already in the partial folder are skipped. On success the shards are consolidated,
the manifest is written last and ``DIR.partial`` is renamed to ``DIR``. An existing ``DIR`` is replaced only with
``overwrite`` and only after the new dataset is complete. Run one build of a folder at a time.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from motioncraft.motion.layout import FPS

FORMAT_NAME = "motioncraft-dataset"
FORMAT_VERSION = 1
SPLITS: tuple[str, ...] = ("train", "val", "test")

MANIFEST = "manifest.json"
MOTION = "motion.npy"
PRESENT = "present.npy"
SEQUENCES = "sequences.jsonl"
STATS = "stats.npz"
FEATURES_DIR = "features"
AUDIO_DIR = "audio"
PARTIAL_SUFFIX = ".partial"


@dataclass(frozen=True)
class FeatureSpan:
    """Where one sequence's frames of one modality sit in ``features/<modality>.npy``."""

    offset: int
    num_frames: int


@dataclass(frozen=True)
class ModalityInfo:
    """A condition modality stored in a dataset: feature width and frames per second."""

    feature_dim: int
    rate: float
    total_frames: int = 0


@dataclass(frozen=True, eq=False)
class SequenceInfo:
    """One stored sequence (a line of ``sequences.jsonl``) and its position ``index`` in the store."""

    index: int
    id: str
    split: str
    offset: int
    num_frames: int
    captions: tuple[str, ...]
    features: Mapping[str, FeatureSpan] = field(default_factory=dict)
    audio: str | None = None
    meta: Mapping[str, Any] = field(default_factory=dict)

    @property
    def seconds(self) -> float:
        return self.num_frames / FPS

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "split": self.split,
            "offset": self.offset,
            "num_frames": self.num_frames,
            "captions": list(self.captions),
            "features": {m: {"offset": s.offset, "num_frames": s.num_frames} for m, s in self.features.items()},
            "audio": self.audio,
            "meta": dict(self.meta),
        }


def partial_dir_of(out_dir: str | Path) -> Path:
    """The sibling folder a build of ``out_dir`` works in: ``DIR.partial``."""
    out_dir = Path(out_dir)
    return out_dir.with_name(out_dir.name + PARTIAL_SUFFIX)


def is_dataset_dir(path: str | Path) -> bool:
    """True when ``path`` is a folder with a manifest (it may still be corrupt; :meth:`~motioncraft.data.store.reader.MotionStore.open` checks)."""
    return (Path(path) / MANIFEST).is_file()
