"""``motioncraft data build humanml3d``: HumanML3D's texts and clip index over AMASS **SMPL-X** motions.

MotionCraft re-extracts HumanML3D's clips from AMASS's SMPL-X release (HumanML3D itself ships joint
features of the SMPL-H release only). The source copy (``--src``)::

    SRC/
      index.csv            HumanML3D's index: source_path,start_frame,end_frame,new_name
      texts/<id>.txt       one caption a line: caption#tokens#start#end
      train.txt val.txt test.txt   ids, one a line
      amass/               AMASS SMPL-X npz tree (or pass --amass PATH), e.g.
        KIT/3/kick_high_left02_stageii.npz

**How ``source_path`` maps to a file.** ``./pose_data/KIT/3/kick_high_left02_poses.npy`` loses ``./pose_data/``
and its ``_poses.npy`` ending; the file looked for is ``<amass>/KIT/3/kick_high_left02_stageii.npz`` (SMPL-X
release naming), then ``..._poses.npz``. The SMPL-X release renamed some dataset folders, so each folder
is tried under its HumanML3D name first, then under the SMPL-X name (:data:`SMPLX_FOLDER_NAMES`, e.g.
``BioMotionLab_NTroje`` -> ``BMLrub``). Rows from HumanAct12 (``humanact12/...``) are not AMASS and are
skipped (counted). Use the gender-neutral SMPL-X release ("SMPL-X N"): MC-Bench bodies are neutral.

**Frames.** ``start_frame``/``end_frame`` index HumanML3D's 20 fps copy of the clip, which HumanML3D made by
keeping every ``d = int(fps / 20)``-th source frame, after cutting the first seconds of a few datasets
(:data:`TRIM_SECONDS`; HumanML3D's ``motion_representation`` script). Clip ``[start, end)`` (Python slice) is
therefore source frames ``[(start + trim) * d, (end + trim) * d)``; it is resampled from the file's
``mocap_frame_rate`` to 30 fps rotation-correctly (:mod:`motioncraft.motion.resample`). Whole clips are
stored; 40-196 frame windows are cut at load time. E.g. a 120 fps file with ``start=20, end=60`` gives
source frames 120..359 and ``floor(239 * 30 / 120) + 1 = 60`` frames at 30 fps.

**Axes.** AMASS is Z-up; MC-Bench (like BEAT2 and the SMPL-X model frame) is Y-up. Reading a file in the
``amass`` convention (:func:`motioncraft.motion.smplx_io.load_motion`) already turns it by -90 degrees about X
(:func:`motioncraft.motion.world.z_up_to_y_up`): ``root_orient`` is pre-multiplied and ``trans`` moved so that
the pelvis (which the root rotates about) lands where the rotation takes it. The floor stays at height 0.

**What is present.** Root, body, fingers, translation and betas (AMASS fits per-subject shapes). Jaw and
face are absent (AMASS captures no face; its jaw is unobserved) and masked out.

**Captions.** ``caption#tokens#start#end``: ``start``/``end`` of 0 (or NaN) mean the whole clip. Other values
name a sub-span in seconds that the caption alone describes; as in HumanML3D's loader each distinct
sub-span becomes its own sequence ``<id>@<start>-<end>`` cut from the clip, and a clip whose captions all
describe sub-spans is not stored whole. Ids starting with ``M`` are HumanML3D's mirrored copies, which
MotionCraft did not use: they are skipped.

Missing AMASS files are counted, listed in the manifest under ``conversion`` and reported as a warning
(an error when none is found). A malformed caption line is an error naming the file and line.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from types import MappingProxyType

from motioncraft.data.converters.common import (
    Report,
    Required,
    log,
    relative,
    require_all,
    short_list,
    write_report,
)
from motioncraft.data.progress import progress_iter
from motioncraft.data.store import DatasetWriter
from motioncraft.errors import InputFileError
from motioncraft.motion.layout import FPS, SLICES
from motioncraft.motion.motion import Motion
from motioncraft.motion.smplx_io import load_motion

NAME = "humanml3d"
LICENCES: tuple[str, ...] = (
    "HumanML3D annotations: MIT (Guo et al., CVPR 2022)",
    "AMASS motions: AMASS licence, non-commercial scientific research only (https://amass.is.tue.mpg.de/license.html)",
)
HUMANML3D_FPS = 20
SPLIT_FILES: tuple[str, ...] = ("train", "val", "test")
INDEX_COLUMNS: tuple[str, ...] = ("source_path", "start_frame", "end_frame", "new_name")
MIRROR_PREFIX = "M"
#: Seconds HumanML3D cut from the start of every clip of these datasets before applying the index.
TRIM_SECONDS: MappingProxyType[str, float] = MappingProxyType(
    {"Eyes_Japan_Dataset": 3.0, "MPI_HDM05": 3.0, "TotalCapture": 1.0, "MPI_Limits": 1.0, "Transitions_mocap": 0.5}
)
#: AMASS dataset folders whose SMPL-X release name differs from the SMPL-H name HumanML3D's index uses.
SMPLX_FOLDER_NAMES: MappingProxyType[str, str] = MappingProxyType(
    {
        "BioMotionLab_NTroje": "BMLrub",
        "DFaust_67": "DFaust",
        "Eyes_Japan_Dataset": "EyesJapanDataset",
        "MPI_HDM05": "HDM05",
        "MPI_Limits": "PosePrior",
        "MPI_mosh": "MoSh",
        "SSM_synced": "SSM",
        "Transitions_mocap": "Transitions",
    }
)
#: Index sources that are not AMASS motions.
NON_AMASS: frozenset[str] = frozenset({"humanact12"})
NPZ_SUFFIXES: tuple[str, ...] = ("_stageii.npz", "_poses.npz")
#: Present in AMASS SMPL-X files but not observed: masked.
ABSENT_SLOTS: tuple[str, ...] = ("pose_jaw", "face_expr", "face_shape")
LAYOUT_HINT = "index.csv, texts/<id>.txt, train.txt, val.txt, test.txt, amass/<dataset>/.../<name>_stageii.npz"


# ------------------------------------------------------------------------------------------------ reading
@dataclass(frozen=True)
class IndexRow:
    """One row of ``index.csv`` (``line`` counts the header as line 1)."""

    source_path: str
    start: int
    end: int
    id: str
    line: int

    @property
    def dataset(self) -> str:
        parts = _source_parts(self.source_path)
        return parts[0] if parts else ""


@dataclass(frozen=True)
class Caption:
    """A caption and the sub-span (seconds) it describes; ``(0, 0)`` is the whole clip."""

    text: str
    start: float = 0.0
    end: float = 0.0

    @property
    def whole(self) -> bool:
        return self.start == 0.0 and self.end == 0.0


def read_index(path: str | Path) -> list[IndexRow]:
    """Parse HumanML3D's ``index.csv``; a malformed row raises :class:`InputFileError` naming its line."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputFileError("does not exist", path=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(f"cannot be read as UTF-8 text ({exc})", path=path) from None
    reader = csv.DictReader(text.splitlines())
    missing = [c for c in INDEX_COLUMNS if c not in (reader.fieldnames or [])]
    if missing:
        raise InputFileError(
            f"is not a HumanML3D index: header lacks {', '.join(missing)} (expected {','.join(INDEX_COLUMNS)})",
            path=path,
        )
    rows = []
    for n, rec in enumerate(reader, start=2):
        try:
            start, end = int(rec["start_frame"]), int(rec["end_frame"])
        except (TypeError, ValueError):
            raise InputFileError(
                f"line {n}: start_frame/end_frame must be integers, got {rec['start_frame']!r}, {rec['end_frame']!r}",
                path=path,
            ) from None
        name = (rec["new_name"] or "").strip()
        if not name or not rec["source_path"]:
            raise InputFileError(f"line {n}: empty source_path or new_name", path=path)
        rows.append(IndexRow(rec["source_path"].strip(), start, end, PurePosixPath(name).stem, n))
    return rows


def read_captions(path: str | Path) -> list[Caption]:
    """Captions of one ``texts/<id>.txt``; a line that is not ``caption#tokens#start#end`` is an error."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(f"cannot be read as UTF-8 text ({exc})", path=path) from None
    out = []
    for n, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        fields = line.split("#")
        if len(fields) < 2 or not fields[0].strip():
            raise InputFileError(
                f"line {n} is not a HumanML3D caption 'caption#tokens#start#end': {line[:60]!r}", path=path
            )
        start = _span_time(fields, 2, path, n)
        end = _span_time(fields, 3, path, n)
        if end < start or (start > 0 and end == 0):
            raise InputFileError(f"line {n}: caption span {start:g}..{end:g} s is empty or reversed", path=path)
        out.append(Caption(fields[0].strip(), start, end))
    return out


def _span_time(fields: list[str], i: int, path: Path, line: int) -> float:
    if len(fields) <= i or not fields[i].strip():
        return 0.0
    try:
        value = float(fields[i])
    except ValueError:
        raise InputFileError(f"line {line}: span time {fields[i]!r} is not a number of seconds", path=path) from None
    if math.isnan(value):
        return 0.0  # HumanML3D's loader treats NaN as "whole clip"
    if value < 0 or math.isinf(value):
        raise InputFileError(f"line {line}: span time {value} must be >= 0 seconds", path=path)
    return value


def read_splits(src: Path) -> dict[str, str]:
    """``id -> split`` from ``train.txt``/``val.txt``/``test.txt``; an id in two splits is an error."""
    out: dict[str, str] = {}
    for split in SPLIT_FILES:
        path = src / f"{split}.txt"
        try:
            ids = [ln.strip() for ln in path.read_text(encoding="utf-8").splitlines() if ln.strip()]
        except (OSError, UnicodeDecodeError) as exc:
            raise InputFileError(f"cannot be read as UTF-8 text ({exc})", path=path) from None
        for seq_id in ids:
            if out.setdefault(seq_id, split) != split:
                raise InputFileError(f"id {seq_id!r} is in both {out[seq_id]}.txt and {split}.txt", path=path)
    return out


# ------------------------------------------------------------------------------------------------ mapping
def _source_parts(source_path: str) -> tuple[str, ...]:
    parts = [p for p in PurePosixPath(source_path.replace("\\", "/")).parts if p not in (".", "")]
    if parts and parts[0] == "pose_data":
        parts = parts[1:]
    return tuple(parts)


def amass_candidates(amass_root: Path, source_path: str) -> tuple[Path, ...]:
    """The SMPL-X npz files ``source_path`` may be, in the order tried (empty for non-AMASS sources)."""
    parts = _source_parts(source_path)
    if len(parts) < 2 or parts[0] in NON_AMASS:
        return ()
    dataset, *middle, name = parts
    stem = PurePosixPath(name).stem
    for ending in ("_poses", "_stageii"):
        if stem.endswith(ending):
            stem = stem[: -len(ending)]
            break
    folders = dict.fromkeys((dataset, SMPLX_FOLDER_NAMES.get(dataset, dataset)))
    return tuple(amass_root.joinpath(folder, *middle, stem + suffix) for folder in folders for suffix in NPZ_SUFFIXES)


def source_frame_range(row_start: int, row_end: int, fps: float, num_frames: int, dataset: str) -> tuple[int, int]:
    """Source frames ``[a, b)`` of index range ``[row_start, row_end)`` at HumanML3D's 20 fps (module docstring)."""
    step = max(1, int(fps / HUMANML3D_FPS))
    trim = int(TRIM_SECONDS.get(dataset, 0.0) * HUMANML3D_FPS)
    n20 = -(-num_frames // step)  # length of HumanML3D's decimated copy
    start, stop, _ = slice(row_start, row_end).indices(max(0, n20 - trim))
    return min(num_frames, (start + trim) * step), min(num_frames, (stop + trim) * step)


# ------------------------------------------------------------------------------------------------ building
@dataclass
class _Clip:
    row: IndexRow
    npz: Path
    split: str
    whole: list[str] = field(default_factory=list)
    spans: dict[tuple[float, float], list[str]] = field(default_factory=dict)

    def ids(self) -> list[str]:
        return ([self.row.id] if self.whole else []) + [span_id(self.row.id, s, e) for s, e in self.spans]


def span_id(seq_id: str, start: float, end: float) -> str:
    """Id of the sequence cut for the captions of sub-span ``[start, end)`` seconds of clip ``seq_id``."""
    return f"{seq_id}@{start:g}-{end:g}"


def _plan(src: Path, amass: Path, report: Report) -> list[_Clip]:
    rows = read_index(src / "index.csv")
    splits = read_splits(src)
    clips: list[_Clip] = []
    texts = src / "texts"
    for row in rows:
        if row.id.startswith(MIRROR_PREFIX):
            report.count("mirrored_skipped")
            continue
        split = splits.get(row.id)
        if split is None:
            report.count("not_in_any_split", row.id)
            continue
        candidates = amass_candidates(amass, row.source_path)
        if not candidates:
            report.count("not_from_amass", row.id)
            continue
        npz = next((p for p in candidates if p.is_file()), None)
        if npz is None:
            report.count("missing_amass_files", relative(candidates[0], amass))
            continue
        text_path = texts / f"{row.id}.txt"
        if not text_path.is_file():
            report.count("missing_texts", row.id)
            continue
        clip = _Clip(row, npz, split)
        for cap in read_captions(text_path):
            if cap.whole:
                clip.whole.append(cap.text)
            else:
                clip.spans.setdefault((cap.start, cap.end), []).append(cap.text)
        if not clip.whole and not clip.spans:
            report.count("no_captions", row.id)
            continue
        clips.append(clip)
    return clips


def convert_clip(npz: Path, row: IndexRow) -> tuple[Motion, dict[str, object]] | None:
    """Clip ``row`` of AMASS SMPL-X file ``npz`` at 30 fps, Y-up, and its provenance; None if the range is empty."""
    motion = load_motion(npz, convention="amass")  # turned from AMASS's Z-up to Y-up
    a, b = source_frame_range(row.start, row.end, motion.fps, motion.num_frames, row.dataset)
    if b - a < 1:
        return None
    assert motion.present is not None  # Motion.__post_init__ turns None into the all-present mask
    present = motion.present.clone()
    for slot in ABSENT_SLOTS:
        present[SLICES[slot]] = False
    cropped = Motion(motion.data[a:b].clone(), motion.fps, present, dict(motion.meta))
    meta: dict[str, object] = {
        "source": str(npz),
        "source_path": row.source_path,
        "source_fps": motion.fps,
        "source_frames": [a, b],
        "index_frames": [row.start, row.end],
        "gender": str(motion.meta.get("gender", "")),
    }
    return cropped.resample(FPS), meta


def build(
    out_dir: str | Path,
    *,
    src: str | Path,
    amass: Path | None = None,
    overwrite: bool = False,
    progress: bool = True,
) -> Path:
    """Build the HumanML3D dataset from ``src`` (layout in the module docstring); returns the dataset folder.

    ``amass`` is the AMASS SMPL-X tree (default ``src/amass``). Interrupted builds resume.
    """
    src = Path(src)
    amass_root = Path(amass) if amass is not None else src / "amass"
    required = [Required(src / "index.csv"), Required(src / "texts", "folder")]
    required += [Required(src / f"{s}.txt") for s in SPLIT_FILES] + [Required(amass_root, "folder")]
    require_all(required, dataset="HumanML3D", root=src, layout_hint=LAYOUT_HINT)

    report = Report()
    clips = _plan(src, amass_root, report)
    missing = report.counts.get("missing_amass_files", 0)
    if not clips:
        examples = short_list(report.lists.get("missing_amass_files", []), 3)
        raise InputFileError(
            f"none of the HumanML3D clips could be built: {missing} AMASS SMPL-X files missing (e.g. {examples}), "
            f"{sum(report.counts.values()) - missing} rows skipped otherwise ({_reasons(report)})",
            path=amass_root,
        )
    if missing:
        log.warning(
            "HumanML3D: %d of %d AMASS SMPL-X files are missing under %s; those clips are skipped (listed in the "
            "manifest under 'conversion')",
            missing,
            missing + len(clips),
            amass_root,
        )
    params = {"src": str(src.resolve()), "amass": str(amass_root.resolve())}
    with DatasetWriter(
        out_dir,
        name=NAME,
        licence=list(LICENCES),
        sources=[src, amass_root],
        overwrite=overwrite,
        params=params,
        description="HumanML3D text-to-motion clips re-extracted from AMASS SMPL-X, 30 fps, Y-up (MC-Bench T2M)",
    ) as writer:
        for clip in progress_iter(clips, len(clips), "HumanML3D clips", enabled=progress):
            if all(writer.has(i) for i in clip.ids()):
                continue
            converted = convert_clip(clip.npz, clip.row)
            if converted is None:
                report.count("empty_clips", clip.row.id)
                continue
            _add_clip(writer, clip, *converted, report)
    write_report(writer.path, report)
    return writer.path


def _add_clip(writer: DatasetWriter, clip: _Clip, motion: Motion, meta: dict[str, object], report: Report) -> None:
    row = clip.row
    assert motion.present is not None  # Motion.__post_init__ turns None into the all-present mask
    data, present = motion.data.numpy(), motion.present.numpy()
    if clip.whole:
        writer.add(row.id, motion=data, present=present, split=clip.split, captions=clip.whole, meta=meta)
    for (start, end), captions in clip.spans.items():
        seq_id = span_id(row.id, start, end)
        try:
            part = motion.crop_seconds(start, end)
        except ValueError:
            report.count("empty_caption_spans", seq_id)
            continue
        writer.add(
            seq_id,
            motion=part.data.numpy(),
            present=present,
            split=clip.split,
            captions=captions,
            meta={**meta, "span_seconds": [start, end], "clip_id": row.id},
        )


def _reasons(report: Report) -> str:
    return ", ".join(f"{k}: {v}" for k, v in sorted(report.counts.items())) or "none"


__all__: tuple[str, ...] = (
    "Caption",
    "IndexRow",
    "amass_candidates",
    "build",
    "convert_clip",
    "read_captions",
    "read_index",
    "read_splits",
    "source_frame_range",
    "span_id",
)
