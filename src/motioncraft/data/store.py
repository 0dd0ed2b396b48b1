"""The on-disk dataset format every MotionCraft command reads, its writer and its reader.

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

Building (:class:`DatasetWriter`) happens in a sibling ``DIR.partial/`` where every added sequence is first
written atomically as its own shard, so an interrupted build (exception, Ctrl-C, ``kill -9``) resumes when the
same build is run again: ids already in the partial folder are skipped. On success the shards are consolidated,
the manifest is written last and ``DIR.partial`` is renamed to ``DIR``. An existing ``DIR`` is replaced only with
``overwrite`` and only after the new dataset is complete. Run one build of a folder at a time.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import math
import re
import shutil
import zipfile
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from motioncraft.data.stats import Stats, StatsAccumulator
from motioncraft.errors import ConfigError, InputFileError, MotionCraftError, OutputExistsError
from motioncraft.io.atomic import atomic_path, atomic_write_text, replace_dir
from motioncraft.motion.layout import FPS, FRAME_DIM

log = logging.getLogger(__name__)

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

_SHARDS_DIR = "shards"
_BUILD_INFO = "build.json"
_MODALITY_RE = re.compile(r"^[a-z][a-z0-9_]{1,31}$")
_MAX_ID_LEN = 200
#: A feature track may differ from ``num_frames * rate / fps`` by this fraction or by one second, whichever is
#: larger, before ``add`` refuses it (catches a wrong declared rate; small audio/motion length drift is normal).
FEATURE_LENGTH_TOLERANCE = 0.10


# ------------------------------------------------------------------------------------------------ records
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
    """True when ``path`` is a folder with a manifest (it may still be corrupt; :meth:`MotionStore.open` checks)."""
    return (Path(path) / MANIFEST).is_file()


# ------------------------------------------------------------------------------------------------ writer
class DatasetWriter:
    """Build a dataset folder; use as a context manager, ``add`` sequences, consolidation happens on exit.

    ``modalities`` maps a condition modality to its feature rate (frames per second); a modality not declared
    here is looked up in the installed modality plugins. ``params`` (JSON-serialisable builder parameters) are
    recorded in the manifest, and a leftover partial build made with other parameters is discarded rather
    than resumed.
    """

    def __init__(
        self,
        out_dir: str | Path,
        name: str,
        licence: str | Sequence[str],
        sources: Sequence[str | Path] = (),
        *,
        overwrite: bool = False,
        params: Mapping[str, Any] | None = None,
        modalities: Mapping[str, float] | None = None,
        description: str = "",
    ):
        self.out_dir = Path(out_dir)
        self.partial_dir = partial_dir_of(self.out_dir)
        self.name = str(name)
        self.licences = [licence] if isinstance(licence, str) else [str(x) for x in licence]
        self.sources = [str(Path(s).resolve()) if not _looks_like_url(str(s)) else str(s) for s in sources]
        self.overwrite = overwrite
        self.params = json.loads(json.dumps(dict(params or {}), default=str))
        self.description = description
        self._declared_rates = {str(k): float(v) for k, v in (modalities or {}).items()}
        self._rates: dict[str, float] = dict(self._declared_rates)
        self._feature_dims: dict[str, int] = {}
        self._records: dict[str, dict[str, Any]] = {}
        self._added: set[str] = set()
        self._open = False

    # -- context management -------------------------------------------------------------
    def __enter__(self) -> DatasetWriter:
        self._check_destination()
        self._prepare_partial()
        self._open = True
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: Any) -> None:
        self._open = False
        if exc_type is None:
            self._finalize()
        elif self._records:
            log.warning(
                "build of %s failed; %d sequences kept in %s for resuming",
                self.out_dir,
                len(self._records),
                self.partial_dir,
            )
        else:  # nothing to resume: leave no empty DIR.partial behind
            shutil.rmtree(self.partial_dir, ignore_errors=True)

    @property
    def path(self) -> Path:
        return self.out_dir

    def __len__(self) -> int:
        return len(self._records)

    def has(self, seq_id: str) -> bool:
        """True when ``seq_id`` is already in this build (added now or by an interrupted earlier run)."""
        return seq_id in self._records

    # -- adding -------------------------------------------------------------------------
    def add(
        self,
        seq_id: str,
        motion: np.ndarray,
        present: np.ndarray,
        split: str,
        captions: Sequence[str],
        features: Mapping[str, np.ndarray] | None = None,
        audio: tuple[np.ndarray, int] | str | Path | None = None,
        meta: Mapping[str, Any] | None = None,
    ) -> bool:
        """Validate and store one sequence; returns False when it was already stored by an earlier run.

        ``motion`` is ``(F, 322)`` at 30 fps; absent values (``present`` False) are stored as the neutral 0.
        ``audio`` is ``(samples, sample_rate)`` or the path of an audio file to copy as is. A bad sequence raises
        :class:`~motioncraft.errors.InputFileError` (a ``ValueError``) naming ``meta["source"]`` when given.
        """
        if not self._open:
            raise RuntimeError("DatasetWriter.add() must be called inside 'with DatasetWriter(...) as writer:'")
        meta = dict(meta or {})
        source = meta.get("source") if isinstance(meta.get("source"), str | Path) else None

        def bad(message: str) -> InputFileError:
            return InputFileError(f"sequence {seq_id!r}: {message}", path=source)

        if not isinstance(seq_id, str) or not seq_id.strip() or len(seq_id) > _MAX_ID_LEN or "\n" in seq_id:
            raise bad(f"id must be a non-empty single-line string of at most {_MAX_ID_LEN} characters")
        if seq_id in self._added:
            raise bad("was already added in this build (ids must be unique)")
        if seq_id in self._records:
            self._added.add(seq_id)
            return False
        motion_arr, present_arr = _check_motion(motion, present, bad)
        if split not in SPLITS:
            raise bad(f"split must be one of {', '.join(SPLITS)}, got {split!r}")
        caption_list = _check_captions(captions, bad)
        feats = {m: self._check_feature(m, arr, motion_arr.shape[0], bad) for m, arr in (features or {}).items()}
        try:
            meta_json = json.loads(json.dumps(meta, allow_nan=False, default=str))
        except (TypeError, ValueError) as exc:
            raise bad(f"meta must be JSON-serialisable ({exc})") from None

        key = _shard_key(seq_id)
        audio_rel = self._write_audio(key, audio, bad) if audio is not None else None
        record = {
            "id": seq_id,
            "key": key,
            "split": split,
            "num_frames": int(motion_arr.shape[0]),
            "captions": caption_list,
            "features": {m: int(a.shape[0]) for m, a in feats.items()},
            "feature_dims": {m: int(a.shape[1]) for m, a in feats.items()},
            "audio": audio_rel,
            "meta": meta_json,
        }
        blob = np.frombuffer(json.dumps(record).encode("utf-8"), dtype=np.uint8)
        with atomic_path(self._shard_path(key)) as tmp:
            # the ignore: numpy's stub types **kwds beside allow_pickle: bool, so it cannot take a dict of arrays
            np.savez(
                tmp,
                motion=motion_arr,
                present=present_arr,
                record=blob,
                **{f"feature__{m}": a for m, a in feats.items()},  # type: ignore[arg-type]
            )
        for m, a in feats.items():
            self._feature_dims.setdefault(m, int(a.shape[1]))
        self._records[seq_id] = record
        self._added.add(seq_id)
        return True

    def _check_feature(self, modality: str, arr: Any, num_frames: int, bad: Any) -> np.ndarray:
        if not isinstance(modality, str) or not _MODALITY_RE.match(modality):
            raise bad(f"feature name {modality!r} must be 2-32 lowercase letters, digits or '_'")
        a = np.asarray(arr)
        if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] < 1:
            raise bad(f"{modality} features have shape {a.shape}, expected (T, D) with T, D >= 1")
        if a.dtype.kind not in "fiu":
            raise bad(f"{modality} features have dtype {a.dtype}, expected numbers")
        a = np.ascontiguousarray(a, dtype=np.float32)
        if not np.isfinite(a).all():
            raise bad(f"{modality} features contain NaN or infinite values")
        dim = self._feature_dims.get(modality)
        if dim is not None and a.shape[1] != dim:
            raise bad(f"{modality} features have {a.shape[1]} dims but earlier sequences have {dim}")
        rate = self._rate(modality)
        expected = num_frames * rate / FPS
        if abs(a.shape[0] - expected) > max(FEATURE_LENGTH_TOLERANCE * expected, rate):
            raise bad(
                f"{modality} features have {a.shape[0]} frames but {num_frames} motion frames at {rate:g} Hz "
                f"need about {round(expected)} (is the declared feature rate right?)"
            )
        return a

    def _rate(self, modality: str) -> float:
        if modality not in self._rates:
            try:
                from motioncraft.plugins.registry import get_modality

                self._rates[modality] = float(get_modality(modality).feature_rate)
            except (ImportError, MotionCraftError, LookupError) as exc:
                raise ConfigError(
                    f"feature rate of modality {modality!r} is unknown ({exc}); declare it with "
                    f"DatasetWriter(..., modalities={{{modality!r}: RATE}})"
                ) from None
        return self._rates[modality]

    def _write_audio(self, key: str, audio: Any, bad: Any) -> str:
        import soundfile as sf

        audio_dir = self.partial_dir / AUDIO_DIR
        if isinstance(audio, str | Path):
            src = Path(audio)
            try:
                sf.info(str(src))
            except Exception as exc:  # soundfile raises several unrelated types for unreadable files
                raise InputFileError(f"audio file cannot be read ({exc})", path=src) from None
            rel = f"{AUDIO_DIR}/{key}{src.suffix.lower() or '.wav'}"
            with atomic_path(self.partial_dir / rel) as tmp:
                shutil.copyfile(src, tmp)
            return rel
        if not (isinstance(audio, tuple) and len(audio) == 2):
            raise bad("audio must be (samples, sample_rate), a file path, or None")
        samples, rate = np.asarray(audio[0]), audio[1]
        if not isinstance(rate, int | np.integer) or rate <= 0:
            raise bad(f"audio sample rate must be a positive integer, got {rate!r}")
        if samples.ndim not in (1, 2) or samples.shape[0] == 0 or samples.dtype.kind != "f":
            raise bad(
                f"audio samples must be a non-empty float array (N,) or (N, C), got {samples.dtype} {samples.shape}"
            )
        if not np.isfinite(samples).all():
            raise bad("audio samples contain NaN or infinite values")
        # FLAC is lossless at 24 bits but clips outside [-1, 1]; such audio is kept exactly as float WAV.
        fmt, suffix, subtype = ("FLAC", ".flac", "PCM_24") if np.abs(samples).max() <= 1.0 else ("WAV", ".wav", "FLOAT")
        rel = f"{AUDIO_DIR}/{key}{suffix}"
        audio_dir.mkdir(parents=True, exist_ok=True)
        with atomic_path(self.partial_dir / rel) as tmp:
            sf.write(str(tmp), samples.astype(np.float32), int(rate), format=fmt, subtype=subtype)
        return rel

    # -- partial folder -----------------------------------------------------------------
    def _shard_path(self, key: str) -> Path:
        return self.partial_dir / _SHARDS_DIR / f"{key}.npz"

    def _build_info(self) -> dict[str, Any]:
        return {
            "format_version": FORMAT_VERSION,
            "name": self.name,
            "params": self.params,
            "modalities": self._declared_rates,
        }

    def _check_destination(self) -> None:
        if not self.out_dir.exists():
            return
        if not self.overwrite:
            raise OutputExistsError("already exists (pass --overwrite to replace it)", path=self.out_dir)
        if not _replaceable(self.out_dir):
            raise OutputExistsError(
                "exists and is not a MotionCraft dataset; refusing to replace it", path=self.out_dir
            )

    def _prepare_partial(self) -> None:
        info_path = self.partial_dir / _BUILD_INFO
        info = self._build_info()
        if self.partial_dir.exists():
            try:
                previous = json.loads(info_path.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                previous = None
            if previous != info:
                log.warning("discarding %s: it was started with other build parameters", self.partial_dir)
                shutil.rmtree(self.partial_dir)
        (self.partial_dir / _SHARDS_DIR).mkdir(parents=True, exist_ok=True)
        if not info_path.exists():
            atomic_write_text(info_path, json.dumps(info, indent=2))
        self._load_shards()

    def _load_shards(self) -> None:
        for shard in sorted((self.partial_dir / _SHARDS_DIR).glob("*.npz")):
            if shard.name.startswith("."):  # a temporary file of an interrupted atomic write
                shard.unlink(missing_ok=True)
                continue
            try:
                with np.load(shard, allow_pickle=False) as z:
                    record = json.loads(z["record"].tobytes().decode("utf-8"))
            except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
                log.warning("dropping unreadable shard %s (%s); its sequence will be rebuilt", shard, exc)
                shard.unlink(missing_ok=True)
                continue
            self._records[record["id"]] = record
            for m, d in record["feature_dims"].items():
                self._feature_dims.setdefault(m, int(d))
        if self._records:
            log.info("resuming %s: %d sequences already built", self.out_dir, len(self._records))

    # -- consolidation ------------------------------------------------------------------
    def _finalize(self) -> None:
        if not self._records:
            raise MotionCraftError("no sequences were added; nothing to build", path=self.out_dir)
        records = sorted(self._records.values(), key=lambda r: r["id"])
        has_train = any(r["split"] == "train" for r in records)
        stats_split = "train" if has_train else "all"
        total = sum(r["num_frames"] for r in records)
        feat_totals = {m: sum(r["features"].get(m, 0) for r in records) for m in sorted(self._feature_dims)}
        part = self.partial_dir
        (part / FEATURES_DIR).mkdir(exist_ok=True)
        present = np.zeros((len(records), FRAME_DIM), dtype=bool)
        acc = StatsAccumulator(FRAME_DIM)
        lines: list[str] = []
        with contextlib.ExitStack() as stack:
            motion_mm = np.lib.format.open_memmap(
                stack.enter_context(atomic_path(part / MOTION)), mode="w+", dtype=np.float32, shape=(total, FRAME_DIM)
            )
            feat_mm = {
                m: np.lib.format.open_memmap(
                    stack.enter_context(atomic_path(part / FEATURES_DIR / f"{m}.npy")),
                    mode="w+",
                    dtype=np.float32,
                    shape=(n, self._feature_dims[m]),
                )
                for m, n in feat_totals.items()
            }
            offset, feat_offset = 0, dict.fromkeys(feat_totals, 0)
            for i, r in enumerate(records):
                with np.load(self._shard_path(r["key"]), allow_pickle=False) as z:
                    motion = z["motion"]
                    motion_mm[offset : offset + r["num_frames"]] = motion
                    present[i] = z["present"]
                    spans = {}
                    for m, n in r["features"].items():
                        feat_mm[m][feat_offset[m] : feat_offset[m] + n] = z[f"feature__{m}"]
                        spans[m] = {"offset": feat_offset[m], "num_frames": n}
                        feat_offset[m] += n
                if r["split"] == "train" or not has_train:
                    acc.update(motion, present[i])
                lines.append(
                    json.dumps(
                        {
                            "id": r["id"],
                            "split": r["split"],
                            "offset": offset,
                            "num_frames": r["num_frames"],
                            "captions": r["captions"],
                            "features": spans,
                            "audio": r["audio"],
                            "meta": r["meta"],
                        }
                    )
                )
                offset += r["num_frames"]
            motion_mm.flush()
            for mm in feat_mm.values():
                mm.flush()
            del motion_mm, feat_mm
        with atomic_path(part / PRESENT) as tmp:
            np.save(tmp, present)
        atomic_write_text(part / SEQUENCES, "\n".join(lines) + "\n")
        stats = acc.result(split=stats_split)
        stats.save(part / STATS)
        self._drop_unreferenced_audio({r["audio"] for r in records if r["audio"]})
        atomic_write_text(part / MANIFEST, json.dumps(self._manifest(records, feat_totals, stats), indent=2) + "\n")
        self._move_into_place()

    def _manifest(self, records: list[dict[str, Any]], feat_totals: dict[str, int], stats: Stats) -> dict[str, Any]:
        from motioncraft import __version__

        counts: dict[str, dict[str, Any]] = {}
        for name in (*SPLITS, "total"):
            chosen = [r for r in records if name in ("total", r["split"])]
            frames = sum(r["num_frames"] for r in chosen)
            counts[name] = {"sequences": len(chosen), "frames": frames, "seconds": round(frames / FPS, 3)}
        return {
            "format": FORMAT_NAME,
            "format_version": FORMAT_VERSION,
            "name": self.name,
            "description": self.description,
            "licences": self.licences,
            "sources": self.sources,
            "created": datetime.now(UTC).isoformat(timespec="seconds"),
            "library_version": __version__,
            "fps": FPS,
            "frame_dim": FRAME_DIM,
            "num_sequences": len(records),
            "total_frames": counts["total"]["frames"],
            "counts": counts,
            "modalities": {
                m: {"feature_dim": self._feature_dims[m], "rate": self._rates[m], "total_frames": n}
                for m, n in feat_totals.items()
            },
            "params": self.params,
            "stats": {"split": stats.split, "std_floor": stats.std_floor, "num_frames": stats.num_frames},
        }

    def _drop_unreferenced_audio(self, keep: set[str]) -> None:
        audio_dir = self.partial_dir / AUDIO_DIR
        if not audio_dir.is_dir():
            return
        for f in audio_dir.iterdir():
            if f"{AUDIO_DIR}/{f.name}" not in keep:
                f.unlink()

    def _move_into_place(self) -> None:
        out = self.out_dir
        if out.exists():
            self._check_destination()  # it may have appeared while we were building
        replace_dir(self.partial_dir, out)
        shutil.rmtree(out / _SHARDS_DIR, ignore_errors=True)
        (out / _BUILD_INFO).unlink(missing_ok=True)


def _check_motion(motion: Any, present: Any, bad: Any) -> tuple[np.ndarray, np.ndarray]:
    m = np.asarray(motion)
    if m.ndim != 2 or m.shape[1] != FRAME_DIM or m.shape[0] < 1:
        raise bad(f"motion has shape {m.shape}, expected (F, {FRAME_DIM}) with F >= 1")
    if m.dtype.kind != "f":
        raise bad(f"motion has dtype {m.dtype}, expected floating point")
    m = np.array(m, dtype=np.float32)
    if not np.isfinite(m).all():
        raise bad("motion contains NaN or infinite values (or values too large for float32)")
    p = np.asarray(present)
    if p.shape != (FRAME_DIM,) or p.dtype != np.bool_:
        raise bad(f"present must be a bool array of shape ({FRAME_DIM},), got {p.dtype} {p.shape}")
    m[:, ~p] = 0.0  # absent values hold the neutral value
    return m, p.copy()


def _check_captions(captions: Any, bad: Any) -> list[str]:
    if isinstance(captions, str) or not isinstance(captions, Sequence):
        raise bad(f"captions must be a list of strings, got {type(captions).__name__}")
    out = []
    for c in captions:
        if not isinstance(c, str) or not c.strip():
            raise bad(f"every caption must be a non-empty string, got {c!r}")
        out.append(c.strip())
    return out


def _shard_key(seq_id: str) -> str:
    """A file-name-safe, collision-free name for ``seq_id`` (readable prefix + hash)."""
    readable = re.sub(r"[^A-Za-z0-9_.-]+", "_", seq_id).strip("._")[:60] or "seq"
    return f"{readable}-{hashlib.sha1(seq_id.encode('utf-8')).hexdigest()[:12]}"


def _replaceable(path: Path) -> bool:
    return path.is_dir() and (is_dataset_dir(path) or not any(path.iterdir()))


def _looks_like_url(s: str) -> bool:
    return "://" in s


# ------------------------------------------------------------------------------------------------ reader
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
