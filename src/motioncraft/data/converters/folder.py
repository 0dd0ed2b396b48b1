"""``motioncraft data build folder``: a folder of your own motion files becomes a MotionCraft dataset.

The source (``--src DIR``) is searched recursively; hidden files and folders are ignored::

    DIR/
      walk_01.npz            a motion: npz in the mc, AMASS (SMPL-X) or BEAT2 convention, detected from its keys
      walk_01.txt            optional captions, one per line
      walk_01.wav            optional audio (.wav .flac .mp3 .ogg .opus .m4a ...), used with --audio-modality
      subject2/jump.bvh      a BVH of the 55-joint SMPL-X skeleton, as `motioncraft export` writes it
      subject2/jump.txt
      captions.csv           optional, instead of or besides .txt files: columns file,caption (one row a caption)
      train.txt val.txt test.txt   optional split lists

**Sequence ids** are the motion files' paths relative to ``DIR`` without the suffix (``subject2/jump``); two
motion files with the same id (``a.npz`` and ``a.bvh``) are an error. Split lists and ``captions.csv`` name
files by id or by relative path with suffix. ``train.txt``, ``val.txt``, ``test.txt`` and ``captions.csv``
directly in ``DIR`` are never motion captions.

**Motion.** npz files are read by :func:`motioncraft.motion.smplx_io.load_motion`, which turns AMASS files
(Z-up, AMASS's world) into MotionCraft's Y-up frame; mc and BEAT2 files are Y-up already. BVH files
are read by :func:`motioncraft.export.bvh_import.load_bvh_motion`; BVH of any other skeleton is refused with
a message that says so. Every motion is resampled to 30 fps rotation-correctly.

**Presence.** A slot is present when the file carries it: hands and jaw only when the file has them (BVH
always does), face expressions only from BEAT2 and mc files, betas when the file has them (BVH: fitted to its
bone offsets). A hand, jaw or expression track that is exactly zero in every frame carries nothing and is
marked absent; AMASS's jaw is unobserved (AMASS captures no face) and is always absent, as in the HumanML3D
converter. Absent values are stored as 0 and masked out of losses and metrics.

**Audio** with the same stem as a motion is assigned to the modality named by ``--audio-modality`` (any
installed modality plugin) and turned into that plugin's features at its own rate; audio is ignored (and
counted in the summary) without ``--audio-modality``. Motion and audio both start at t = 0; audio up to 0.5 s
shorter than its motion crops the motion, more is an error (:func:`.common.align_to_audio`). ``--copy-audio``
stores the audio files in the dataset.

**Splits.** When any of ``train.txt``/``val.txt``/``test.txt`` exists, they decide: one id (or relative path)
a line; files listed in none are skipped (counted). Otherwise the files are split 80/10/10 at random, by
file, reproducibly from ``--seed`` (10 % rounded half up each for val and test, the rest train).

**Errors.** A file that cannot be read stops the build with a one-line error naming it; with ``--skip-bad``
it is skipped and listed in the summary (manifest ``conversion``, printed by the CLI) with the reason. An
interrupted or stopped build resumes when run again with the same files.
"""

from __future__ import annotations

import csv
import hashlib
import json
import re
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Annotated, Any

import numpy as np

from motioncraft.data.converters.common import Report, align_to_audio, relative, write_report
from motioncraft.data.progress import progress_iter
from motioncraft.data.store import SPLITS, DatasetWriter, partial_dir_of
from motioncraft.errors import InputFileError
from motioncraft.motion.layout import FPS, SLICES
from motioncraft.motion.motion import Motion

NAME = "folder"
DEFAULT_LICENCE = "not stated (the user's own data)"
CAPTIONS_CSV = "captions.csv"
SPLIT_FRACTIONS: MappingProxyType[str, float] = MappingProxyType({"val": 0.1, "test": 0.1})
AUDIO_SUFFIXES: frozenset[str] = frozenset(
    {".wav", ".flac", ".mp3", ".ogg", ".oga", ".opus", ".m4a", ".aac", ".webm", ".aif", ".aiff"}
)
CAPTION_SUFFIX = ".txt"
#: Slots whose all-zero track means "not captured".
ZERO_MEANS_ABSENT: tuple[str, ...] = ("pose_hand", "pose_jaw", "face_expr")
#: Slots absent from every AMASS file whatever they hold (AMASS captures no face; its jaw is unobserved).
AMASS_ABSENT: tuple[str, ...] = ("pose_jaw",)
_RESERVED = frozenset({*(f"{s}.txt" for s in SPLITS), CAPTIONS_CSV})


# ------------------------------------------------------------------------------------------------ reading motion
def _read_npz(path: Path) -> Motion:
    from motioncraft.motion.smplx_io import detect_convention, load_motion

    motion = load_motion(path)
    with np.load(path, allow_pickle=False) as npz:  # load_motion has validated the archive
        convention = detect_convention(npz.files)
    if convention == "amass":  # load_motion has turned it from AMASS's Z-up world into Y-up
        assert motion.present is not None  # Motion.__post_init__ turns None into the all-present mask
        present = motion.present.clone()
        for slot in AMASS_ABSENT:
            present[SLICES[slot]] = False
        motion = Motion(motion.data, motion.fps, present, motion.meta)
    return Motion(motion.data, motion.fps, motion.present, {**motion.meta, "convention": str(convention)})


def _read_bvh(path: Path) -> Motion:
    from motioncraft.export.bvh_import import load_bvh_motion

    return load_bvh_motion(path)


#: Motion file suffix -> reader (a Motion at the file's own frame rate, Y up).
MOTION_READERS: MappingProxyType[str, Callable[[Path], Motion]] = MappingProxyType(
    {".npz": _read_npz, ".bvh": _read_bvh}
)


def read_motion(path: str | Path) -> Motion:
    """The motion of one file of a folder source: Y up, 30 fps, presence as the module docstring says."""
    path = Path(path)
    reader = MOTION_READERS.get(path.suffix.lower())
    if reader is None:
        raise InputFileError(f"is not a motion file (expected {', '.join(MOTION_READERS)})", path=path)
    motion = reader(path)
    source_fps = motion.fps
    if motion.fps != FPS:
        motion = motion.resample(FPS)
    assert motion.present is not None  # Motion.__post_init__ turns None into the all-present mask
    present = motion.present.clone()
    for slot in ZERO_MEANS_ABSENT:
        if not bool(motion.slot(slot).any()):
            present[SLICES[slot]] = False
    return Motion(motion.data, motion.fps, present, {**motion.meta, "source_fps": source_fps})


# ------------------------------------------------------------------------------------------------ scanning
@dataclass(frozen=True)
class Entry:
    """One motion file of the source folder and what goes with it."""

    id: str
    motion: Path
    captions: tuple[str, ...]
    audio: Path | None
    split: str = "train"


@dataclass
class _Scan:
    motions: dict[str, Path]
    captions: dict[str, Path]
    audio: dict[str, Path]


def _walk(root: Path, exclude: Iterable[Path]) -> list[Path]:
    excluded = {p.resolve() for p in exclude}
    out: list[Path] = []

    def visit(folder: Path) -> None:
        for p in sorted(folder.iterdir()):
            if p.name.startswith("."):
                continue
            if p.resolve() in excluded:
                continue
            if p.is_dir():
                visit(p)
            elif p.is_file():
                out.append(p)

    visit(root)
    return out


def _key(root: Path, path: Path) -> str:
    return path.relative_to(root).with_suffix("").as_posix()


def scan(src: Path, report: Report, *, exclude: Iterable[Path] = (), fail: Callable[[InputFileError], None]) -> _Scan:
    """Find the motion files under ``src`` and their same-stem caption and audio files."""
    found = _Scan({}, {}, {})
    for path in _walk(src, exclude):
        rel = path.relative_to(src).as_posix()
        suffix = path.suffix.lower()
        if path.parent == src and path.name.lower() in _RESERVED:
            continue
        key = _key(src, path)
        if suffix in MOTION_READERS:
            table, what = found.motions, "motion"
        elif suffix == CAPTION_SUFFIX:
            table, what = found.captions, "caption"
        elif suffix in AUDIO_SUFFIXES:
            table, what = found.audio, "audio"
        else:
            report.count("other_files_ignored", rel)
            continue
        if key in table:
            fail(
                InputFileError(
                    f"two {what} files for one sequence ({relative(table[key], src)} and {rel}); keep one", path=path
                )
            )
            continue
        table[key] = path
    for key, path in sorted({**found.captions, **found.audio}.items()):
        if key not in found.motions:
            report.count("files_without_motion", relative(path, src))
    return found


def read_caption_file(path: Path) -> list[str]:
    """Captions of a same-stem ``.txt``: one a line, blank lines skipped."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(f"cannot be read as UTF-8 text ({exc})", path=path) from None
    return [" ".join(line.split()) for line in text.splitlines() if line.strip()]


def read_captions_csv(path: Path) -> dict[str, list[str]]:
    """``file -> captions`` from ``captions.csv`` (columns ``file,caption``; several rows per file allowed)."""
    try:
        rows = list(csv.DictReader(path.read_text(encoding="utf-8-sig").splitlines()))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputFileError(f"cannot be read as CSV text ({exc})", path=path) from None
    if rows and not {"file", "caption"} <= set(rows[0]):
        raise InputFileError(f"must have columns file,caption; header is {','.join(rows[0])}", path=path)
    out: dict[str, list[str]] = {}
    for n, row in enumerate(rows, start=2):
        name, caption = (row.get("file") or "").strip(), " ".join((row.get("caption") or "").split())
        if not name or not caption:
            raise InputFileError(f"line {n}: empty file or caption", path=path)
        out.setdefault(name, []).append(caption)
    return out


def read_split_lists(src: Path) -> dict[str, str] | None:
    """``name -> split`` from ``train.txt``/``val.txt``/``test.txt`` in ``src``; None when there are none."""
    paths = {s: src / f"{s}.txt" for s in SPLITS}
    if not any(p.is_file() for p in paths.values()):
        return None
    out: dict[str, str] = {}
    for split, path in paths.items():
        if not path.is_file():
            continue
        try:
            names = [ln.strip() for ln in path.read_text(encoding="utf-8-sig").splitlines() if ln.strip()]
        except (OSError, UnicodeDecodeError) as exc:
            raise InputFileError(f"cannot be read as UTF-8 text ({exc})", path=path) from None
        for name in names:
            if out.setdefault(name, split) != split:
                raise InputFileError(f"{name!r} is in both {out[name]}.txt and {split}.txt", path=path)
    return out


def random_splits(ids: list[str], seed: int) -> dict[str, str]:
    """80/10/10 by file, reproducible from ``seed``: 10 % of the files (rounded half up) each for val and test."""
    order = np.random.default_rng(seed).permutation(len(ids))
    out = dict.fromkeys(ids, "train")
    start = 0
    for split, fraction in SPLIT_FRACTIONS.items():
        n = int(np.floor(fraction * len(ids) + 0.5))
        for i in order[start : start + n]:
            out[ids[int(i)]] = split
        start += n
    return out


def _resolve(table: Mapping[str, Any], motions: Mapping[str, Path], src: Path) -> tuple[dict[str, Any], list[str]]:
    """Re-key ``table`` (by id or relative path with suffix) by sequence id; returns it and the unknown names."""
    by_path = {p.relative_to(src).as_posix(): key for key, p in motions.items()}
    out: dict[str, Any] = {}
    unknown = []
    for name, value in table.items():
        clean = name.replace("\\", "/").strip("/")
        key = clean if clean in motions else by_path.get(clean)
        if key is None:
            unknown.append(name)
        else:
            out[key] = value
    return out, unknown


def plan(
    src: Path, report: Report, *, seed: int, exclude: Iterable[Path], fail: Callable[[InputFileError], None]
) -> list[Entry]:
    """The sequences to build from ``src``, with their captions, audio and split."""
    found = scan(src, report, exclude=exclude, fail=fail)
    if not found.motions:
        raise InputFileError(
            f"no motion files ({', '.join(sorted(MOTION_READERS))}) found in this folder or below it", path=src
        )
    csv_captions: dict[str, list[str]] = {}
    if (src / CAPTIONS_CSV).is_file():
        csv_captions, unknown = _resolve(read_captions_csv(src / CAPTIONS_CSV), found.motions, src)
        for name in unknown:
            report.count("caption_rows_without_motion", name)
    listed = read_split_lists(src)
    if listed is None:
        splits = random_splits(sorted(found.motions), seed)
    else:
        splits, unknown = _resolve(listed, found.motions, src)
        for name in unknown:
            report.count("split_entries_without_motion", name)
    entries = []
    for key, path in sorted(found.motions.items()):
        split = splits.get(key)
        if split is None:
            report.count("not_in_any_split", relative(path, src))
            continue
        captions: list[str] = []
        if key in found.captions:
            try:
                captions += read_caption_file(found.captions[key])
            except InputFileError as exc:
                fail(exc)
                continue
        captions += [c for c in csv_captions.get(key, []) if c not in captions]
        entries.append(Entry(key, path, tuple(captions), found.audio.get(key), split))
    return entries


def source_digest(src: Path, entries: list[Entry]) -> str:
    """A fingerprint of the files a build reads, so a partial build of other files is not resumed."""
    h = hashlib.sha256()
    extra = [src / f"{s}.txt" for s in SPLITS] + [src / CAPTIONS_CSV]
    for e in entries:
        for p in (e.motion, e.audio):
            if p is not None:
                h.update(f"{relative(p, src)}:{p.stat().st_size}\n".encode())
        h.update(json.dumps([e.split, list(e.captions)]).encode())
    for p in extra:
        if p.is_file():
            h.update(p.name.encode() + p.read_bytes())
    return h.hexdigest()[:16]


# ------------------------------------------------------------------------------------------------ converting
def convert(entry: Entry, src: Path, modality: Any | None, *, copy_audio: bool) -> dict[str, Any]:
    """Keyword arguments of :meth:`DatasetWriter.add` for one entry (``modality``: a ModalitySpec or None)."""
    from motioncraft.audio.load import audio_duration

    motion = read_motion(entry.motion)
    assert motion.present is not None  # Motion.__post_init__ turns None into the all-present mask
    data = motion.data.numpy()
    meta: dict[str, Any] = {"source": str(entry.motion), "file": relative(entry.motion, src), **motion.meta}
    features: dict[str, np.ndarray] = {}
    audio = None
    if entry.audio is not None and modality is not None:
        feats = np.asarray(modality.extract(entry.audio), dtype=np.float32)
        align = align_to_audio(
            data.shape[0],
            feats.shape[0],
            float(modality.feature_rate),
            audio_duration(entry.audio),
            audio_path=entry.audio,
            motion_path=entry.motion,
        )
        data = data[: align.motion_frames]
        features[modality.name] = feats[: align.feature_frames]
        meta.update(align.meta, audio_source=str(entry.audio))
        audio = entry.audio if copy_audio else None
    return {
        "seq_id": entry.id,
        "motion": data,
        "present": motion.present.numpy(),
        "split": entry.split,
        "captions": list(entry.captions),
        "features": features,
        "audio": audio,
        "meta": meta,
    }


def _dataset_name(src: Path) -> str:
    name = re.sub(r"[^a-z0-9_-]+", "-", src.resolve().name.lower()).strip("-")
    return name or NAME


def build(
    out_dir: str | Path,
    *,
    src: str | Path,
    audio_modality: Annotated[
        str, "installed modality plugin that turns each motion's same-stem audio into features"
    ] = "",
    name: Annotated[str, "dataset name (default: the source folder's name)"] = "",
    licence: Annotated[str, "licence of your data, recorded in the manifest"] = DEFAULT_LICENCE,
    skip_bad: Annotated[bool, "skip unreadable files (listed in the summary) instead of stopping"] = False,
    copy_audio: Annotated[bool, "store the audio files in the dataset"] = False,
    seed: int = 0,
    overwrite: bool = False,
    progress: bool = True,
) -> Path:
    """Build a dataset from the motion files under ``src`` (layout in the module docstring); returns its folder."""
    src = Path(src)
    if not src.is_dir():
        raise InputFileError("is not a folder of motion files", path=src)
    spec = None
    if audio_modality:
        from motioncraft.plugins.registry import get_modality

        spec = get_modality(audio_modality)
    report = Report()

    def fail(exc: InputFileError) -> None:
        if not skip_bad:
            raise exc
        report.count("bad_files", f"{relative(exc.path, src) if exc.path else '?'}: {exc.reason}")

    out_dir = Path(out_dir)
    entries = plan(src, report, seed=seed, exclude=(out_dir, partial_dir_of(out_dir)), fail=fail)
    if not entries:
        reasons = ", ".join(f"{k.replace('_', ' ')}: {v}" for k, v in sorted(report.counts.items()))
        raise InputFileError(f"no motion file left to build ({reasons})", path=src)
    params = {
        "src": str(src.resolve()),
        "audio_modality": audio_modality or None,
        "seed": int(seed),
        "copy_audio": copy_audio,
        "files": source_digest(src, entries),
    }
    with DatasetWriter(
        out_dir,
        name=name or _dataset_name(src),
        licence=licence,
        sources=[src],
        overwrite=overwrite,
        params=params,
        modalities={spec.name: float(spec.feature_rate)} if spec is not None else None,
        description=f"motions from {src.resolve().name}/ (motioncraft data build folder)",
    ) as writer:
        for entry in progress_iter(entries, len(entries), f"{src.name}/ motions", enabled=progress):
            if not writer.has(entry.id):
                try:
                    item = convert(entry, src, spec, copy_audio=copy_audio)
                    writer.add(**item)
                except InputFileError as exc:
                    fail(exc)
                    continue
                if "cropped_frames" in item["meta"]:
                    report.count("cropped_to_audio", entry.id)
            if not entry.captions:
                report.count("without_captions", entry.id)
            if entry.audio is not None and spec is None:
                report.count("audio_ignored_without_audio_modality", entry.id)
    write_report(writer.path, report)
    return writer.path


__all__: tuple[str, ...] = (
    "MOTION_READERS",
    "Entry",
    "build",
    "plan",
    "random_splits",
    "read_caption_file",
    "read_captions_csv",
    "read_motion",
    "read_split_lists",
    "source_digest",
)
