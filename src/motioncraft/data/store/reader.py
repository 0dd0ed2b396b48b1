"""Reading a built dataset folder (the format of :mod:`motioncraft.data.store.format`), memory-mapped."""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from motioncraft.data.stats import Stats
from motioncraft.data.store.format import (
    FEATURES_DIR,
    FORMAT_NAME,
    FORMAT_VERSION,
    MANIFEST,
    MOTION,
    PARTIAL_SUFFIX,
    PRESENT,
    SEQUENCES,
    SPLITS,
    STATS,
    FeatureSpan,
    ModalityInfo,
    SequenceInfo,
    partial_dir_of,
)
from motioncraft.errors import ConfigError, InputFileError
from motioncraft.motion.layout import FPS, FRAME_DIM


class MotionStore:
    """A built dataset opened for reading; motion and features are memory-mapped, never loaded whole.

    The memory maps are opened lazily and are not pickled, so DataLoader workers (fork or spawn) each map the
    files themselves instead of receiving a copy of the data.
    """

    def __init__(
        self,
        path: Path,
        manifest: dict[str, Any],
        sequences: tuple[SequenceInfo, ...],
        present: np.ndarray,
        stats: Stats,
        modalities: Mapping[str, ModalityInfo],
    ):
        self.path = path
        self.manifest = manifest
        self._sequences = sequences
        self._present = present
        self.stats = stats
        self.modalities: Mapping[str, ModalityInfo] = dict(modalities)  # plain dict: must pickle
        self._by_id = {s.id: s.index for s in sequences}
        self._motion: np.ndarray | None = None
        self._features: dict[str, np.ndarray] = {}

    # -- opening ------------------------------------------------------------------------
    @classmethod
    def open(cls, path: str | Path) -> MotionStore:
        """Open and validate dataset folder ``path``; any problem raises :class:`InputFileError` naming the file."""
        path = Path(path)
        if not path.is_dir():
            hint = ""
            if partial_dir_of(path).is_dir():
                hint = f" (an interrupted build left {partial_dir_of(path).name}; re-run the build to resume it)"
            raise InputFileError(f"dataset folder not found{hint}", path=path)
        manifest = _read_manifest(path)
        total = manifest["total_frames"]
        motion_shape = _npy_shape(path / MOTION, np.float32)
        if motion_shape != (total, FRAME_DIM):
            raise InputFileError(f"has shape {motion_shape}, manifest says ({total}, {FRAME_DIM})", path=path / MOTION)
        modalities = _read_modalities(path, manifest)
        sequences = _read_sequences(path / SEQUENCES, manifest, modalities)
        present_path = path / PRESENT
        try:
            present = np.load(present_path, allow_pickle=False)
        except (OSError, ValueError, EOFError) as exc:
            raise InputFileError(f"cannot read ({exc})", path=present_path) from None
        if present.dtype != np.bool_ or present.shape != (len(sequences), FRAME_DIM):
            raise InputFileError(
                f"is {present.dtype} {present.shape}, expected bool ({len(sequences)}, {FRAME_DIM})", path=present_path
            )
        stats = Stats.load(path / STATS, dim=FRAME_DIM)
        return cls(path, manifest, sequences, present, stats, modalities)

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_motion"] = None
        state["_features"] = {}
        return state

    # -- arrays -------------------------------------------------------------------------
    @property
    def motion_array(self) -> np.ndarray:
        """All frames ``(total_frames, 322)`` as a read-only ``np.memmap``."""
        if self._motion is None:
            self._motion = np.load(self.path / MOTION, mmap_mode="r", allow_pickle=False)
        return self._motion

    def feature_array(self, modality: str) -> np.ndarray:
        """All frames of ``modality`` as a read-only ``np.memmap``."""
        if modality not in self.modalities:
            raise KeyError(f"dataset {self.name!r} has no {modality!r} features (it has: {self._modality_list()})")
        if modality not in self._features:
            self._features[modality] = np.load(
                self.path / FEATURES_DIR / f"{modality}.npy", mmap_mode="r", allow_pickle=False
            )
        return self._features[modality]

    def motion(self, i: int | SequenceInfo) -> np.ndarray:
        """Frames ``(F, 322)`` of sequence ``i``: a read-only view into the memory map."""
        s = self._info(i)
        return self.motion_array[s.offset : s.offset + s.num_frames]

    def features(self, i: int | SequenceInfo, modality: str) -> np.ndarray:
        """Condition features ``(T, D)`` of sequence ``i``: a read-only view into the memory map."""
        s = self._info(i)
        span = s.features.get(modality)
        if span is None:
            raise KeyError(f"sequence {s.id!r} has no {modality!r} features")
        return self.feature_array(modality)[span.offset : span.offset + span.num_frames]

    def present(self, i: int | SequenceInfo) -> np.ndarray:
        """``(322,)`` bool: which values of sequence ``i`` are real data."""
        return self._present[self._info(i).index]

    def audio_path(self, i: int | SequenceInfo) -> Path | None:
        s = self._info(i)
        return None if s.audio is None else self.path / s.audio

    # -- sequences ----------------------------------------------------------------------
    @property
    def name(self) -> str:
        return str(self.manifest["name"])

    @property
    def present_array(self) -> np.ndarray:
        """``(num_sequences, 322)`` bool, all sequences."""
        return self._present

    def __len__(self) -> int:
        return len(self._sequences)

    def __iter__(self) -> Iterator[SequenceInfo]:
        return iter(self._sequences)

    def __getitem__(self, i: int) -> SequenceInfo:
        return self._sequences[i]

    def index_of(self, seq_id: str) -> int:
        try:
            return self._by_id[seq_id]
        except KeyError:
            raise KeyError(f"dataset {self.name!r} has no sequence {seq_id!r}") from None

    def split(self, name: str) -> list[SequenceInfo]:
        """The sequences of split ``name`` (train, val or test), in storage order."""
        if name not in SPLITS:
            raise ConfigError(f"unknown split {name!r}; expected one of {', '.join(SPLITS)}")
        return [s for s in self._sequences if s.split == name]

    def summary(self, *, caption_examples: int = 3) -> dict[str, Any]:
        """A JSON-serialisable description (what ``motioncraft data info`` shows)."""
        from motioncraft.motion.layout import LOCAL_PARTS

        m = self.manifest
        parts = {p.name: round(float(self._present[:, list(p.dims)].any(axis=1).mean()), 4) for p in LOCAL_PARTS}
        examples = [s.captions[0] for s in self.split("train")[:caption_examples] if s.captions]
        if not examples:
            examples = [s.captions[0] for s in self._sequences[:caption_examples] if s.captions]
        counts = {k: {**v, "minutes": round(v["frames"] / FPS / 60.0, 2)} for k, v in m["counts"].items()}
        return {
            "path": str(self.path),
            "name": self.name,
            "description": m.get("description", ""),
            "format_version": m["format_version"],
            "library_version": m.get("library_version"),
            "created": m.get("created"),
            "licences": m.get("licences", []),
            "sources": m.get("sources", []),
            "fps": m["fps"],
            "frame_dim": m["frame_dim"],
            "counts": counts,
            "modalities": {k: {"feature_dim": v.feature_dim, "rate": v.rate} for k, v in self.modalities.items()},
            "present_parts": parts,
            "audio_sequences": sum(1 for s in self._sequences if s.audio),
            "caption_examples": examples,
            "params": m.get("params", {}),
            "stats": m.get("stats", {}),
        }

    def _info(self, i: int | SequenceInfo) -> SequenceInfo:
        return i if isinstance(i, SequenceInfo) else self._sequences[i]

    def _modality_list(self) -> str:
        return ", ".join(self.modalities) or "none"


def _read_manifest(path: Path) -> dict[str, Any]:
    mpath = path / MANIFEST
    if not mpath.is_file():
        hint = "re-run the build to finish it" if path.name.endswith(PARTIAL_SUFFIX) else "build it again"
        raise InputFileError(f"incomplete dataset: {MANIFEST} is missing ({hint})", path=path)
    try:
        m = json.loads(mpath.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InputFileError(f"incomplete dataset: cannot read the manifest ({exc})", path=mpath) from None
    if not isinstance(m, dict) or m.get("format") != FORMAT_NAME:
        raise InputFileError(f"is not a MotionCraft dataset manifest (format != {FORMAT_NAME!r})", path=mpath)
    if m.get("format_version") != FORMAT_VERSION:
        raise InputFileError(
            f"dataset format version {m.get('format_version')!r} is not supported (this MotionCraft reads "
            f"{FORMAT_VERSION}); rebuild the dataset",
            path=mpath,
        )
    checks = {
        "name": str,
        "total_frames": int,
        "num_sequences": int,
        "counts": dict,
        "modalities": dict,
        "fps": int | float,
        "frame_dim": int,
    }
    for key, typ in checks.items():
        if not isinstance(m.get(key), typ) or isinstance(m.get(key), bool):
            raise InputFileError(f"manifest field {key!r} is missing or has the wrong type", path=mpath)
    if m["frame_dim"] != FRAME_DIM or not math.isclose(float(m["fps"]), FPS):
        raise InputFileError(
            f"stores {m['frame_dim']} values at {m['fps']} fps; MotionCraft expects {FRAME_DIM} at {FPS:g}", path=mpath
        )
    return m


def _read_modalities(path: Path, manifest: dict[str, Any]) -> dict[str, ModalityInfo]:
    out = {}
    for name, spec in manifest["modalities"].items():
        fpath = path / FEATURES_DIR / f"{name}.npy"
        try:
            info = ModalityInfo(int(spec["feature_dim"]), float(spec["rate"]), int(spec["total_frames"]))
        except (KeyError, TypeError, ValueError):
            raise InputFileError(f"manifest entry of modality {name!r} is malformed", path=path / MANIFEST) from None
        shape = _npy_shape(fpath, np.float32)
        if shape != (info.total_frames, info.feature_dim):
            raise InputFileError(
                f"has shape {shape}, manifest says ({info.total_frames}, {info.feature_dim})", path=fpath
            )
        out[name] = info
    return out


def _npy_shape(path: Path, dtype: type) -> tuple[int, ...]:
    try:
        arr = np.load(path, mmap_mode="r", allow_pickle=False)
    except FileNotFoundError:
        raise InputFileError("is missing", path=path) from None
    except (OSError, ValueError, EOFError) as exc:
        raise InputFileError(f"cannot be read as a .npy array ({exc})", path=path) from None
    if arr.dtype != dtype:
        raise InputFileError(f"has dtype {arr.dtype}, expected {np.dtype(dtype)}", path=path)
    return tuple(arr.shape)


def _read_sequences(
    path: Path, manifest: dict[str, Any], modalities: Mapping[str, ModalityInfo]
) -> tuple[SequenceInfo, ...]:
    try:
        lines = [ln for ln in path.read_text(encoding="utf-8").splitlines() if ln.strip()]
    except FileNotFoundError:
        raise InputFileError("is missing", path=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(f"cannot be read ({exc})", path=path) from None
    if len(lines) != manifest["num_sequences"]:
        raise InputFileError(f"has {len(lines)} sequences, manifest says {manifest['num_sequences']}", path=path)
    out: list[SequenceInfo] = []
    offset = 0
    feat_offset = dict.fromkeys(modalities, 0)
    for n, line in enumerate(lines, start=1):
        try:
            d = json.loads(line)
            spans = {m: FeatureSpan(int(v["offset"]), int(v["num_frames"])) for m, v in d.get("features", {}).items()}
            info = SequenceInfo(
                index=n - 1,
                id=str(d["id"]),
                split=str(d["split"]),
                offset=int(d["offset"]),
                num_frames=int(d["num_frames"]),
                captions=tuple(str(c) for c in d.get("captions", [])),
                features=spans,
                audio=d.get("audio"),
                meta=dict(d.get("meta", {})),
            )
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            raise InputFileError(f"line {n} is not a valid sequence record ({exc})", path=path) from None
        if info.split not in SPLITS:
            raise InputFileError(f"line {n}: unknown split {info.split!r}", path=path)
        if info.offset != offset or info.num_frames < 1:
            raise InputFileError(
                f"line {n}: offset/num_frames ({info.offset}, {info.num_frames}) do not follow the "
                f"previous sequence (expected offset {offset})",
                path=path,
            )
        for m, span in spans.items():
            if m not in feat_offset:
                raise InputFileError(f"line {n}: features {m!r} are not declared in the manifest", path=path)
            if span.offset != feat_offset[m] or span.num_frames < 1:
                raise InputFileError(
                    f"line {n}: {m} feature offset {span.offset} does not follow the previous "
                    f"sequence (expected {feat_offset[m]})",
                    path=path,
                )
            feat_offset[m] += span.num_frames
        offset += info.num_frames
        out.append(info)
    if offset != manifest["total_frames"]:
        raise InputFileError(f"sequences cover {offset} frames, manifest says {manifest['total_frames']}", path=path)
    for m, n in feat_offset.items():
        if n != modalities[m].total_frames:
            raise InputFileError(
                f"{m} features cover {n} frames, manifest says {modalities[m].total_frames}", path=path
            )
    if len({s.id for s in out}) != len(out):
        raise InputFileError("sequence ids are not unique", path=path)
    return tuple(out)
