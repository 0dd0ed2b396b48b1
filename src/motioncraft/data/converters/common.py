"""Pieces the real-dataset converters share: source checks, audio/motion alignment, the conversion report."""

from __future__ import annotations

import json
import logging
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from motioncraft.errors import InputFileError
from motioncraft.io.atomic import atomic_write_text
from motioncraft.motion.layout import FPS

log = logging.getLogger("motioncraft.data.converters")

#: Audio may be this much shorter than its motion before a build refuses the pair; within it the motion is
#: cropped to the audio and the crop is recorded in the sequence's meta (``cropped_frames``).
AUDIO_SHORTFALL_TOLERANCE_S = 0.5
#: Manifest key under which a converter records what it skipped and why.
REPORT_KEY = "conversion"
_LIST_LIMIT = 12


@dataclass(frozen=True)
class Required:
    """A path a source copy must have: ``kind`` is ``"file"`` or ``"folder"``."""

    path: Path
    kind: str = "file"

    def exists(self) -> bool:
        return self.path.is_dir() if self.kind == "folder" else self.path.is_file()


def require_all(required: Iterable[Required], *, dataset: str, root: Path, layout_hint: str = "") -> None:
    """Raise ONE :class:`InputFileError` listing every missing path of a source copy (none: return)."""
    missing = [r for r in required if not r.exists()]
    if not missing:
        return
    items = [f"{relative(r.path, root)}{'/' if r.kind == 'folder' else ''}" for r in missing]
    hint = f"; expected layout: {layout_hint}" if layout_hint else ""
    raise InputFileError(
        f"the {dataset} source copy is incomplete, {len(missing)} missing: {short_list(items)}{hint}", path=root
    )


def short_list(items: Sequence[str], limit: int = _LIST_LIMIT) -> str:
    """``a, b, c`` — or the first ``limit`` items and ``(+N more)``."""
    shown = ", ".join(items[:limit])
    return shown if len(items) <= limit else f"{shown} (+{len(items) - limit} more)"


def relative(path: Path, root: Path) -> str:
    """``path`` relative to ``root`` when inside it (for messages), else as is."""
    try:
        return str(path.relative_to(root))
    except ValueError:
        return str(path)


@dataclass(frozen=True)
class Alignment:
    """How many motion and feature frames a (motion, audio) pair keeps, and what was cut."""

    motion_frames: int
    feature_frames: int
    meta: Mapping[str, float | int]


def align_to_audio(
    num_frames: int,
    num_feature_frames: int,
    feature_rate: float,
    audio_seconds: float,
    *,
    audio_path: Path,
    motion_path: Path,
    tolerance_s: float = AUDIO_SHORTFALL_TOLERANCE_S,
) -> Alignment:
    """Make a motion and its audio features cover the same time, both starting at t = 0.

    Audio longer than the motion (the usual case: recordings run on) loses its extra feature frames. Audio
    shorter than the motion by at most ``tolerance_s`` crops the motion to the audio; by more it is an error
    naming both files and durations, since such a pair is usually the wrong file or a truncated download.
    """
    motion_s = num_frames / FPS
    if audio_seconds + tolerance_s < motion_s:
        raise InputFileError(
            f"audio is {audio_seconds:.2f} s but its motion {motion_path.name} is {motion_s:.2f} s "
            f"(shorter by {motion_s - audio_seconds:.2f} s, more than the {tolerance_s:g} s tolerance)",
            path=audio_path,
        )
    audio_frames = num_feature_frames * FPS / feature_rate
    keep = max(1, min(num_frames, int(round(audio_frames))))
    keep_feat = max(1, min(num_feature_frames, int(round(keep * feature_rate / FPS))))
    meta: dict[str, float | int] = {"audio_seconds": round(float(audio_seconds), 4)}
    if keep < num_frames:
        meta["cropped_frames"] = num_frames - keep
        meta["motion_seconds_before_crop"] = round(motion_s, 4)
    return Alignment(keep, keep_feat, meta)


@dataclass
class Report:
    """What a conversion skipped and why; written into the manifest under :data:`REPORT_KEY`."""

    counts: dict[str, int] = field(default_factory=dict)
    lists: dict[str, list[str]] = field(default_factory=dict)

    def count(self, reason: str, item: str | None = None, n: int = 1) -> None:
        self.counts[reason] = self.counts.get(reason, 0) + n
        if item is not None:
            self.lists.setdefault(reason, []).append(item)

    def to_json(self) -> dict[str, Any]:
        return {"counts": dict(sorted(self.counts.items())), **{k: v for k, v in sorted(self.lists.items())}}


def write_report(dataset_dir: Path, report: Report) -> None:
    """Add ``report`` to a finished dataset's manifest (atomically; the dataset stays valid either way)."""
    path = Path(dataset_dir) / "manifest.json"
    manifest = json.loads(path.read_text(encoding="utf-8"))
    manifest[REPORT_KEY] = report.to_json()
    atomic_write_text(path, json.dumps(manifest, indent=2) + "\n")


def load_float_array(path: Path, *, what: str) -> np.ndarray:
    """A numeric ``.npy`` array read without pickle; every problem is an :class:`InputFileError` naming it."""
    try:
        arr = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise InputFileError(f"{what} file does not exist", path=path) from None
    except (OSError, ValueError, EOFError) as exc:
        raise InputFileError(f"cannot be read as a .npy {what} array ({exc})", path=path) from None
    if not isinstance(arr, np.ndarray) or arr.dtype.kind not in "fiu":
        raise InputFileError(f"{what} array must hold numbers, got {getattr(arr, 'dtype', type(arr))}", path=path)
    return arr
