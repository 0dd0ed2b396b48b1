"""Building a dataset folder (the format of :mod:`motioncraft.data.store.format`): shards, resume, consolidation."""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import re
import shutil
import zipfile
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from motioncraft.data.stats import Stats, StatsAccumulator
from motioncraft.data.store.format import (
    AUDIO_DIR,
    FEATURES_DIR,
    FORMAT_NAME,
    FORMAT_VERSION,
    MANIFEST,
    MOTION,
    PRESENT,
    SEQUENCES,
    SPLITS,
    STATS,
    is_dataset_dir,
    partial_dir_of,
)
from motioncraft.errors import ConfigError, InputFileError, MotionCraftError, OutputExistsError
from motioncraft.io.atomic import atomic_path, atomic_write_text, replace_dir
from motioncraft.motion.layout import FPS, FRAME_DIM

log = logging.getLogger(__name__)

_SHARDS_DIR = "shards"
_BUILD_INFO = "build.json"
_MODALITY_RE = re.compile(r"^[a-z][a-z0-9_]{1,31}$")
_MAX_ID_LEN = 200
#: A feature track may differ from ``num_frames * rate / fps`` by this fraction or by one second, whichever is
#: larger, before ``add`` refuses it (catches a wrong declared rate; small audio/motion length drift is normal).
FEATURE_LENGTH_TOLERANCE = 0.10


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
            except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, NotImplementedError) as exc:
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
