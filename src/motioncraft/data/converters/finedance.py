"""``motioncraft data build finedance``: FineDance dances with music features and genre captions (MC-Bench M2D).

The source copy (``--src``)::

    SRC/
      motion/<id>.npy         (N, 315) float, 30 fps: root translation 3 + 52 SMPL-H joints x 6D rotation
      music_wav/<id>.wav      the song
      label_json/<id>.json    {"name": song, "style1": genre, "style2": style, ...}

ids are FineDance's three-digit song numbers (``001`` .. ``211``). The labels are FineDance's per-song JSON
files, read as the MotionCraft authors' loader reads them (``style1`` is the genre, ``style2`` the style,
``name`` the song). ``--labels FILE`` replaces them with one file: JSON ``{id: {"genre", "style", "song"}}``
or CSV with columns ``id,genre,style,song``.

**Split.** FineDance@Genre ("cross-genre", the split the paper reports): the 20 test songs FineDance lists
less the two on its ignore list (120, 130) give the 18 test songs of :data:`CROSS_GENRE_TEST`; the ignored
songs (116-123, 130, 202) are not built; every other song is train (the split has no val part).
``--split-file FILE`` replaces it: JSON ``{"train": [ids], "val": [ids], "test": [ids], "ignore": [ids]}``,
where songs listed nowhere are train.

**Rotations.** FineDance wrote its 6D rotations with PyTorch3D's ``matrix_to_rotation_6d``: the first two
ROWS of each rotation matrix (``rot6d`` convention ``"rows"`` of :mod:`motioncraft.geometry.rotations`;
reading them as columns would silently invert every joint rotation). They are decoded by Gram-Schmidt to
axis-angle and mapped SMPL-H -> SMPL-X directly (:mod:`.smplh`); jaw, face and betas are absent.

**Floor.** FineDance's translations are not grounded (the authors added 1.3 m to the height). With
``--ground`` (default) each dance is lifted so that its feet stand on y = 0 like BEAT2 and AMASS: the floor
is estimated from the foot joints by forward kinematics (:func:`motioncraft.skeleton.floor_height`) and
placed at the neutral body's toe-joint height above its soles.

**Music features** come from the wav through the installed ``music`` modality plugin and are cut to the
motion's span (audio shorter by more than 0.5 s is an error, see :func:`.common.align_to_audio`).
``--trim-start S`` drops the first S seconds of motion and music (the authors dropped 12 s).
**Caption**: "A dancer is performing a {genre} dance in the {style} style to the rhythm of the {song} song."
"""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from motioncraft.audio.load import audio_duration, audio_info, load_audio
from motioncraft.data.converters.common import (
    AUDIO_SHORTFALL_TOLERANCE_S,
    Report,
    Required,
    align_to_audio,
    load_float_array,
    require_all,
    short_list,
    write_report,
)
from motioncraft.data.converters.smplh import SMPLH_NUM_JOINTS, smplh_to_mcbench
from motioncraft.data.progress import progress_iter
from motioncraft.data.store import SPLITS, DatasetWriter
from motioncraft.errors import ConfigError, InputFileError
from motioncraft.geometry.rotations import Rot6D, rot6d_to_axis_angle
from motioncraft.motion.layout import FPS, SLICES
from motioncraft.plugins.spec import ModalitySpec
from motioncraft.skeleton.contact import floor_height
from motioncraft.skeleton.fk import joint_positions
from motioncraft.skeleton.kinematic_tree import JOINT_INDEX
from motioncraft.skeleton.rest_pose import rest_joints, rest_stature

NAME = "finedance"
LICENCE = "FineDance: see FineDance terms (Li et al., ICCV 2023; https://github.com/li-ronghui/FineDance)"
MODALITY = "music"
MOTION_DIR, AUDIO_DIR, LABEL_DIR = "motion", "music_wav", "label_json"
MOTION_WIDTH = 3 + SMPLH_NUM_JOINTS * 6
ROT6D_CONVENTION: Rot6D = "rows"
CAPTION = "A dancer is performing a {genre} dance in the {style} style to the rhythm of the {song} song."
#: FineDance@Genre test songs (FineDance's list of 20 less the ignored 120 and 130).
CROSS_GENRE_TEST: tuple[str, ...] = (
    "063", "132", "143", "036", "098", "198", "012", "211", "193",
    "179", "065", "137", "161", "092", "037", "109", "204", "144",
)  # fmt: skip
#: Songs FineDance's loaders leave out of the cross-genre split.
CROSS_GENRE_IGNORE: tuple[str, ...] = ("116", "117", "118", "119", "120", "121", "122", "123", "202", "130")
LAYOUT_HINT = f"{MOTION_DIR}/<id>.npy, {AUDIO_DIR}/<id>.wav, {LABEL_DIR}/<id>.json (or --labels FILE)"


@dataclass(frozen=True)
class Label:
    genre: str
    style: str
    song: str

    def caption(self) -> str:
        return CAPTION.format(genre=self.genre, style=self.style, song=self.song)


# ------------------------------------------------------------------------------------------------ labels/splits
def read_label_json(path: Path) -> Label:
    """One FineDance ``label_json/<id>.json`` (keys ``style1`` genre, ``style2`` style, ``name`` song)."""
    d = _read_json(path)
    return _label(d, {"genre": "style1", "style": "style2", "song": "name"}, path, "")


def read_labels_file(path: str | Path) -> dict[str, Label]:
    """``id -> Label`` from a JSON ``{id: {genre, style, song}}`` or a CSV ``id,genre,style,song`` file."""
    path = Path(path)
    keys = {"genre": "genre", "style": "style", "song": "song"}
    if path.suffix.lower() == ".csv":
        try:
            rows = list(csv.DictReader(path.read_text(encoding="utf-8-sig").splitlines()))
        except (OSError, UnicodeDecodeError) as exc:
            raise InputFileError(f"cannot be read as UTF-8 text ({exc})", path=path) from None
        out = {}
        for n, row in enumerate(rows, start=2):
            seq_id = _song_id((row.get("id") or "").strip())
            if not seq_id:
                raise InputFileError(f"line {n}: empty id (columns must be id,genre,style,song)", path=path)
            out[seq_id] = _label(row, keys, path, f"line {n}: ")
        return out
    d = _read_json(path)
    return {_song_id(str(k)): _label(v, keys, path, f"entry {k!r}: ") for k, v in d.items()}


def _label(d: object, keys: Mapping[str, str], path: Path, where: str) -> Label:
    if not isinstance(d, Mapping):
        raise InputFileError(f"{where}expected an object with {', '.join(keys.values())}", path=path)
    values = {}
    for field, key in keys.items():
        v = d.get(key)
        if not isinstance(v, str | int | float) or isinstance(v, bool) or not str(v).strip():
            raise InputFileError(f"{where}{key!r} is missing or empty", path=path)
        values[field] = " ".join(str(v).split())
    return Label(**values)


def _read_json(path: Path) -> dict:
    try:
        d = json.loads(path.read_text(encoding="utf-8-sig"))
    except FileNotFoundError:
        raise InputFileError("does not exist", path=path) from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InputFileError(f"is not valid JSON ({exc})", path=path) from None
    if not isinstance(d, dict):
        raise InputFileError("must hold a JSON object", path=path)
    return d


def _song_id(seq_id: str) -> str:
    return seq_id.zfill(3) if seq_id.isdigit() else seq_id


def read_split_file(path: str | Path) -> tuple[dict[str, str], set[str]]:
    """``(id -> split, ignored ids)`` from a JSON split file (see the module docstring)."""
    path = Path(path)
    d = _read_json(path)
    unknown = set(d) - {*SPLITS, "ignore"}
    if unknown:
        raise InputFileError(f"unknown keys {sorted(unknown)}; expected train, val, test, ignore", path=path)
    splits: dict[str, str] = {}
    for split in SPLITS:
        for seq_id in _id_list(d.get(split, []), path, split):
            if splits.setdefault(seq_id, split) != split:
                raise InputFileError(f"song {seq_id!r} is in both {splits[seq_id]} and {split}", path=path)
    return splits, set(_id_list(d.get("ignore", []), path, "ignore"))


def _id_list(v: object, path: Path, key: str) -> list[str]:
    if not isinstance(v, list) or not all(isinstance(x, str | int) and not isinstance(x, bool) for x in v):
        raise InputFileError(f"{key!r} must be a list of song ids", path=path)
    return [_song_id(str(x)) for x in v]


def cross_genre_split() -> tuple[dict[str, str], set[str]]:
    """FineDance@Genre: ``(test ids -> "test", ignored ids)``; every other song is train."""
    return dict.fromkeys(CROSS_GENRE_TEST, "test"), set(CROSS_GENRE_IGNORE)


# ------------------------------------------------------------------------------------------------ motion
def decode_motion(array: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    """FineDance ``(N, 315)`` -> SMPL-H axis-angle rotations ``(N, 52, 3)`` and translation ``(N, 3)`` (float64)."""
    x = torch.from_numpy(np.asarray(array, dtype=np.float64))
    rot6d = x[:, 3:].reshape(x.shape[0], SMPLH_NUM_JOINTS, 6)
    return rot6d_to_axis_angle(rot6d, convention=ROT6D_CONVENTION), x[:, :3]


def load_finedance_motion(path: Path) -> np.ndarray:
    """A validated ``(N, 315)`` float64 FineDance motion array."""
    arr = load_float_array(path, what="FineDance motion")
    if arr.ndim != 2 or arr.shape[1] != MOTION_WIDTH or arr.shape[0] < 1:
        hint = (
            " (that is FineDance's 319-value feature file with foot contacts; use the raw motion/)"
            if (arr.ndim == 2 and arr.shape[1] == MOTION_WIDTH + 4)
            else ""
        )
        raise InputFileError(f"has shape {arr.shape}, expected (frames, {MOTION_WIDTH}){hint}", path=path)
    arr = arr.astype(np.float64)
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        raise InputFileError(f"has non-finite values at frame {int(np.flatnonzero(bad)[0])}", path=path)
    return arr


def ground_offset(motion: torch.Tensor) -> float:
    """Height to add to ``trans`` so the motion's feet stand on y = 0 (soles of the neutral body)."""
    joints = joint_positions(motion.to(torch.float64), betas_from_motion=False)
    toe_above_sole = (
        rest_joints(dtype=torch.float64)[JOINT_INDEX["left_foot"], 1] - rest_stature(dtype=torch.float64).sole
    )
    return float(toe_above_sole - floor_height(joints))


def convert_motion(path: Path, *, ground: bool = True) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
    """``(F, 322)`` float32 motion, ``(322,)`` present mask and meta of FineDance motion file ``path``."""
    rotations, trans = decode_motion(load_finedance_motion(path))
    data, present = smplh_to_mcbench(rotations, trans)
    meta: dict[str, float] = {}
    if ground:
        lift = ground_offset(data)
        data[:, SLICES["trans"].start + 1] += lift
        meta["ground_offset_m"] = round(lift, 5)
    return data.to(torch.float32).numpy(), present.numpy(), meta


def _trimmed_audio(path: Path, trim_start: float, num_frames: int) -> Path | tuple[np.ndarray, int]:
    """The audio to store with a dance: the file itself, or its samples over the kept span when trimmed."""
    if trim_start == 0:
        return path
    info = audio_info(path)
    samples, rate = load_audio(path, target_sr=info.sample_rate, mono=False)
    first = int(round(trim_start * rate))
    return samples[first : first + int(round(num_frames / FPS * rate))], rate


# ------------------------------------------------------------------------------------------------ building
@dataclass(frozen=True)
class Song:
    id: str
    split: str
    motion: Path
    audio: Path
    label: Label


def build(
    out_dir: str | Path,
    *,
    src: str | Path,
    labels: Path | None = None,
    split_file: Path | None = None,
    ground: bool = True,
    trim_start: float = 0.0,
    copy_audio: bool = False,
    overwrite: bool = False,
    progress: bool = True,
) -> Path:
    """Build the FineDance dataset from ``src`` (layout in the module docstring); returns the dataset folder.

    ``trim_start`` seconds are dropped from the start of every dance and its music. Interrupted builds resume.
    """
    from motioncraft.plugins.registry import get_modality

    src = Path(src)
    if not trim_start >= 0:
        raise ConfigError(f"trim_start must be >= 0 seconds, got {trim_start}")
    required = [Required(src / MOTION_DIR, "folder"), Required(src / AUDIO_DIR, "folder")]
    required += [Required(Path(labels))] if labels is not None else [Required(src / LABEL_DIR, "folder")]
    required += [Required(Path(split_file))] if split_file is not None else []
    require_all(required, dataset="FineDance", root=src, layout_hint=LAYOUT_HINT)

    splits, ignored = read_split_file(split_file) if split_file is not None else cross_genre_split()
    table = read_labels_file(labels) if labels is not None else None
    report = Report()
    motions = []
    for motion in sorted((src / MOTION_DIR).glob("*.npy")):
        if motion.stem in ignored:
            report.count("ignored_by_split", motion.stem)
        else:
            motions.append(motion)
    if not motions:
        raise InputFileError(f"no FineDance motions (*.npy) to build in {MOTION_DIR}/", path=src)
    audio = {m.stem: src / AUDIO_DIR / f"{m.stem}.wav" for m in motions}
    missing = [Required(p) for p in audio.values()]
    if table is None:
        missing += [Required(src / LABEL_DIR / f"{m.stem}.json") for m in motions]
    require_all(missing, dataset="FineDance", root=src, layout_hint=LAYOUT_HINT)
    if table is None:  # read every label before converting anything: a bad one stops the build early
        table = {m.stem: read_label_json(src / LABEL_DIR / f"{m.stem}.json") for m in motions}
    unlabelled = [m.stem for m in motions if m.stem not in table]
    if unlabelled:
        raise InputFileError(f"has no genre/style/song for songs {short_list(unlabelled)}", path=labels)
    songs = [Song(m.stem, splits.get(m.stem, "train"), m, audio[m.stem], table[m.stem]) for m in motions]
    absent_tests = sorted(set(s for s, split in splits.items() if split == "test") - {s.id for s in songs})
    if absent_tests:
        report.count("test_songs_missing", n=len(absent_tests))
        report.lists["test_songs_missing"] = absent_tests

    spec = get_modality(MODALITY)
    params = {
        "src": str(src.resolve()),
        "labels": None if labels is None else str(Path(labels).resolve()),
        "split_file": None if split_file is None else str(Path(split_file).resolve()),
        "ground": ground,
        "trim_start": trim_start,
        "copy_audio": copy_audio,
    }
    with DatasetWriter(
        out_dir,
        name=NAME,
        licence=LICENCE,
        sources=[src],
        overwrite=overwrite,
        params=params,
        modalities={MODALITY: float(spec.feature_rate)},
        description="FineDance music-to-dance with music features and genre captions (MC-Bench M2D, @Genre split)",
    ) as writer:
        for song in progress_iter(songs, len(songs), "FineDance songs", enabled=progress):
            if writer.has(song.id):
                continue
            writer.add(**convert_song(song, spec, ground=ground, trim_start=trim_start, copy_audio=copy_audio))
    write_report(writer.path, report)
    return writer.path


def convert_song(
    song: Song, spec: ModalitySpec, *, ground: bool = True, trim_start: float = 0.0, copy_audio: bool = False
) -> dict[str, Any]:
    """Keyword arguments of :meth:`DatasetWriter.add` for one song."""
    label = song.label
    data, present, meta = convert_motion(song.motion, ground=ground)
    feats = np.asarray(spec.extract(song.audio), dtype=np.float32)
    rate = float(spec.feature_rate)
    align = align_to_audio(
        data.shape[0],
        feats.shape[0],
        rate,
        audio_duration(song.audio),
        audio_path=song.audio,
        motion_path=song.motion,
        tolerance_s=AUDIO_SHORTFALL_TOLERANCE_S,
    )
    data, feats = data[: align.motion_frames], feats[: align.feature_frames]
    skip = int(round(trim_start * FPS))
    if skip >= data.shape[0]:
        raise InputFileError(
            f"is {data.shape[0] / FPS:.1f} s long, not more than trim_start={trim_start:g} s", path=song.motion
        )
    data, feats = data[skip:], feats[int(round(trim_start * rate)) :]
    return {
        "seq_id": song.id,
        "motion": data,
        "present": present,
        "split": song.split,
        "captions": [label.caption()],
        "features": {MODALITY: feats},
        "audio": _trimmed_audio(song.audio, trim_start, data.shape[0]) if copy_audio else None,
        "meta": {
            "source": str(song.motion),
            "audio_source": str(song.audio),
            "genre": label.genre,
            "style": label.style,
            "song": label.song,
            "trim_start_s": trim_start,
            **meta,
            **align.meta,
        },
    }
