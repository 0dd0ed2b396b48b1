"""Source copies of HumanML3D/AMASS, BEAT2 and FineDance in their published layouts, written from a known motion.

For converter tests and recipe smoke runs: a :class:`KnownMotion` is a smooth SMPL-X motion defined at any
time, and the writers put it into exactly the files the datasets publish (key names, shapes, dtypes, axes and
frame rates), so that a converter's output can be compared with the motion itself. The writers use their own
conventions code (scipy rotations), never the converters'. Each takes ``mutate`` options that break one thing
(an axis, a frame rate, a key name) so tests can show that a comparison notices.

Layouts (see ``docs/datasets.md`` for the sources of each fact):

* AMASS SMPL-X ``*_stageii.npz``: ``gender``, ``surface_model_type``, ``mocap_frame_rate`` (float64),
  ``mocap_time_length``, ``markers_latent``, ``latent_labels``, ``markers_latent_vids`` (a pickled object array),
  ``trans`` (N,3), ``poses`` (N,165), ``betas`` (16,), ``num_betas``, ``root_orient``, ``pose_body``,
  ``pose_hand``, ``pose_jaw``, ``pose_eye``; float64; world Z up.
* BEAT2 ``smplxflame_30/<id>.npz``: ``betas`` (300,) float32, ``poses`` (N,165) float32, ``expressions`` (N,100)
  float64, ``trans`` (N,3) float64, ``model`` 'smplx2020', ``gender`` 'neutral', ``mocap_frame_rate`` int32 30;
  Y up. ``wave16k/<id>.wav`` 16 kHz mono, ``textgrid/<id>.TextGrid``, ``train_test_split.csv`` (id,type).
* FineDance ``motion/<id>.npy`` (N,315) float32 = root translation 3 + 52 SMPL-H joints x 6D (first two rows
  of each rotation matrix, PyTorch3D's ``matrix_to_rotation_6d``), 30 fps, Y up; ``music_wav/<id>.wav``;
  ``label_json/<id>.json`` with ``name``, ``style1`` (genre), ``style2`` (style).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from motioncraft.motion.layout import FRAME_DIM, NUM_BETAS, NUM_EXPRESSION, SLICES, joint_dims

__all__ = [
    "AMASS_FPS_KEY",
    "KnownMotion",
    "amass_stageii_arrays",
    "beat2_arrays",
    "finedance_array",
    "write_amass_stageii",
    "write_audio",
    "write_beat2_source",
    "write_finedance_source",
    "write_humanml3d_source",
    "write_textgrid",
    "y_up_to_z_up",
]

AMASS_FPS_KEY = "mocap_frame_rate"
#: SMPL-X joints an SMPL-H motion drives (body 0..21, fingers 25..54), in SMPL-H order.
SMPLH_JOINTS: tuple[int, ...] = tuple(range(22)) + tuple(range(25, 55))
_ROTATION_JOINTS: tuple[int, ...] = tuple(range(23)) + tuple(range(25, 55))


@dataclass(frozen=True)
class KnownMotion:
    """A smooth whole-body SMPL-X motion at any time ``t`` (seconds): MC-Bench layout, Y up, metres.

    Every stored joint rotates along its own sinusoid (|axis-angle| < 1.2 rad, far from the pi wrap), the root
    turns and tilts, the pelvis walks forward at about 1.3 m above the floor; ``face``/``jaw``/``hands``/
    ``betas`` switch those slots off (SMPL-H data has no face, jaw or shape).
    """

    seed: int = 0
    face: bool = True
    jaw: bool = True
    hands: bool = True
    betas: bool = True

    def _params(self) -> dict[str, np.ndarray]:
        rng = np.random.default_rng(self.seed)
        return {
            "amp": rng.uniform(0.1, 0.4, size=(55, 3)),
            "freq": rng.uniform(0.5, 2.5, size=(55, 3)),
            "phase": rng.uniform(0, 2 * np.pi, size=(55, 3)),
            "expr": rng.normal(scale=0.5, size=(100, 2)),
            "betas": rng.normal(scale=0.8, size=NUM_BETAS),
        }

    def at(self, times: Sequence[float] | np.ndarray) -> np.ndarray:
        """``(N, 322)`` float64 frames at ``times`` seconds."""
        t = np.asarray(times, dtype=np.float64)[:, None]
        p = self._params()
        data = np.zeros((t.shape[0], FRAME_DIM))
        for j in _ROTATION_JOINTS:
            if (j == 22 and not self.jaw) or (j >= 25 and not self.hands):
                continue
            data[:, joint_dims(j)] = p["amp"][j] * np.sin(p["freq"][j] * t + p["phase"][j])
        data[:, SLICES["root_orient"]] = np.concatenate(
            [0.2 * np.sin(0.9 * t), 1.0 * np.sin(0.4 * t + 0.3), 0.15 * np.cos(1.1 * t)], axis=1
        )
        data[:, SLICES["trans"]] = np.concatenate(
            [0.3 * np.sin(0.5 * t) + 0.1 * t, 1.3 + 0.04 * np.sin(3.0 * t), 0.6 * t], axis=1
        )
        if self.face:
            expr = p["expr"][:NUM_EXPRESSION]
            data[:, SLICES["face_expr"]] = expr[:, 0] * np.sin((1 + expr[:, 1]) * t)
        if self.betas:
            data[:, SLICES["betas"]] = p["betas"]
        return data

    def expressions(self, times: Sequence[float] | np.ndarray) -> np.ndarray:
        """BEAT2's 100 FLAME expression coefficients: the 50 of the layout, then 50 more."""
        t = np.asarray(times, dtype=np.float64)[:, None]
        e = self._params()["expr"]
        return e[:, 0] * np.sin((1 + e[:, 1]) * t)


# ------------------------------------------------------------------------------------------------ rotations
def _rotation(aa: np.ndarray):
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(np.asarray(aa, dtype=np.float64).reshape(-1, 3))


def _smplx_poses(frames: np.ndarray) -> np.ndarray:
    """The SMPL-X 165-value ``poses`` (root, body 21, jaw, eyes 2, hands 30) of ``(N, 322)`` frames."""
    poses = np.zeros((frames.shape[0], 165))
    poses[:, 0:66] = frames[:, 0:66]
    poses[:, 66:69] = frames[:, SLICES["pose_jaw"]]
    poses[:, 75:165] = frames[:, SLICES["pose_hand"]]
    return poses


def y_up_to_z_up(frames: np.ndarray, rest_pelvis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Root orientation and translation of ``(N, 322)`` Y-up frames in a Z-up world (+90 degrees about X).

    SMPL-X poses the pelvis at ``rest_pelvis + trans`` and rotates the body about it, so a world rotation ``W``
    gives ``root' = W root`` and ``trans' = W (rest_pelvis + trans) - rest_pelvis``.
    """
    from scipy.spatial.transform import Rotation

    w = Rotation.from_euler("x", 90, degrees=True)
    root = (w * _rotation(frames[:, SLICES["root_orient"]])).as_rotvec()
    trans = w.apply(rest_pelvis + frames[:, SLICES["trans"]]) - rest_pelvis
    return root, trans


def rot6d_rows(aa: np.ndarray) -> np.ndarray:
    """PyTorch3D's ``matrix_to_rotation_6d``: the first two rows of each rotation matrix, ``(..., 6)``."""
    m = _rotation(aa).as_matrix()
    return m[:, :2, :].reshape(*np.asarray(aa).shape[:-1], 6)


# ------------------------------------------------------------------------------------------------ AMASS
def amass_stageii_arrays(
    known: KnownMotion, fps: float, num_frames: int, *, mutate: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """The arrays of an AMASS SMPL-X ``*_stageii.npz`` of ``known`` sampled at ``fps`` (frame ``n`` at ``n / fps``).

    ``mutate``: ``up="y"`` keeps the Y-up frame (wrong axis), ``declared_fps=X`` writes another rate than the
    samples have, ``rename={old: new}`` renames keys.
    """
    from motioncraft.skeleton.rest_pose import rest_joints

    mutate = dict(mutate or {})
    frames = known.at(np.arange(num_frames) / fps)
    betas16 = np.zeros(16)
    betas16[:NUM_BETAS] = frames[0, SLICES["betas"]]
    import torch

    rest_pelvis = rest_joints(torch.from_numpy(betas16[:NUM_BETAS]), dtype=torch.float64)[0].numpy()
    root, trans = (
        (frames[:, SLICES["root_orient"]], frames[:, SLICES["trans"]])
        if mutate.get("up") == "y"
        else y_up_to_z_up(frames, rest_pelvis)
    )
    poses = _smplx_poses(frames)
    poses[:, 0:3] = root
    arrays: dict[str, Any] = {
        "gender": np.array("neutral"),
        "surface_model_type": np.array("smplx"),
        AMASS_FPS_KEY: np.array(float(mutate.get("declared_fps", fps))),
        "mocap_time_length": np.array(num_frames / fps),
        "markers_latent": np.zeros((53, 3)),
        "latent_labels": np.array([f"M{i:02d}" for i in range(53)]),
        "markers_latent_vids": np.array({f"M{i:02d}": i for i in range(53)}, dtype=object),
        "trans": trans,
        "poses": poses,
        "betas": betas16,
        "num_betas": np.array(16),
        "root_orient": poses[:, 0:3],
        "pose_body": poses[:, 3:66],
        "pose_hand": poses[:, 75:165],
        "pose_jaw": poses[:, 66:69],
        "pose_eye": poses[:, 69:75],
    }
    for old, new in dict(mutate.get("rename", {})).items():
        arrays[new] = arrays.pop(old)
    return arrays


def write_amass_stageii(
    path: Path, known: KnownMotion, fps: float, num_frames: int, *, mutate: Mapping[str, Any] | None = None
) -> Path:
    """Write :func:`amass_stageii_arrays` to ``path`` (an object array inside, as in the real files)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, **amass_stageii_arrays(known, fps, num_frames, mutate=mutate))
    return path


def write_humanml3d_source(
    src: Path,
    rows: Sequence[str],
    texts: Mapping[str, str],
    splits: Mapping[str, Sequence[str]],
    amass_files: Mapping[str, tuple[KnownMotion, float, int]],
    *,
    mutate: Mapping[str, Any] | None = None,
) -> Path:
    """A HumanML3D source copy: ``index.csv`` (``rows`` after the header), ``texts/<id>.txt``, split lists and
    ``amass/<relative path>`` stageii files of ``(known motion, fps, frames)``."""
    src.mkdir(parents=True, exist_ok=True)
    (src / "index.csv").write_text("source_path,start_frame,end_frame,new_name\n" + "\n".join(rows) + "\n")
    (src / "texts").mkdir(exist_ok=True)
    for seq_id, text in texts.items():
        (src / "texts" / f"{seq_id}.txt").write_text(text, encoding="utf-8")
    for split in ("train", "val", "test"):
        (src / f"{split}.txt").write_text("".join(f"{i}\n" for i in splits.get(split, ())))
    for rel, (known, fps, frames) in amass_files.items():
        write_amass_stageii(src / "amass" / rel, known, fps, frames, mutate=mutate)
    return src


# ------------------------------------------------------------------------------------------------ audio, TextGrid
def write_audio(path: Path, seconds: float, *, sr: int = 16000, channels: int = 1, seed: int = 0) -> Path:
    """A non-silent PCM16 WAV: noise bursts on a 120 bpm grid over a quiet tone."""
    import soundfile as sf

    rng = np.random.default_rng(seed)
    t = np.arange(int(round(seconds * sr))) / sr
    y = 0.05 * np.sin(2 * np.pi * 220.0 * t) + ((t % 0.5) < 0.06) * rng.normal(scale=0.3, size=t.shape)
    path.parent.mkdir(parents=True, exist_ok=True)
    sf.write(str(path), np.repeat(y[:, None], channels, axis=1).astype(np.float32), sr, subtype="PCM_16")
    return path


def write_textgrid(path: Path, words: Sequence[tuple[float, float, str]], end: float) -> Path:
    """A Praat long-format TextGrid with one ``words`` interval tier."""
    intervals, t = [], 0.0
    for start, stop, text in words:
        if start > t:
            intervals.append((t, start, ""))
        intervals.append((start, stop, text))
        t = stop
    if t < end:
        intervals.append((t, end, ""))
    lines = [
        'File type = "ooTextFile"', 'Object class = "TextGrid"', "", "xmin = 0", f"xmax = {end}", "tiers? <exists>",
        "size = 1", "item []:", "    item [1]:", '        class = "IntervalTier"', '        name = "words"',
        "        xmin = 0", f"        xmax = {end}", f"        intervals: size = {len(intervals)}",
    ]  # fmt: skip
    for n, (a, b, text) in enumerate(intervals, start=1):
        lines += [f"        intervals [{n}]:", f"            xmin = {a}", f"            xmax = {b}",
                  f'            text = "{text}"']  # fmt: skip
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


# ------------------------------------------------------------------------------------------------ BEAT2
def beat2_arrays(
    known: KnownMotion, num_frames: int, *, fps: int = 30, mutate: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """The arrays of a BEAT2 ``smplxflame_30/<id>.npz`` of ``known`` sampled at ``fps`` (BEAT2 publishes 30).

    ``mutate``: ``up="z"`` turns the world Z up (wrong axis), ``declared_fps=X``, ``rename={old: new}``.
    """
    mutate = dict(mutate or {})
    times = np.arange(num_frames) / fps
    frames = known.at(times)
    poses = _smplx_poses(frames)
    trans = frames[:, SLICES["trans"]]
    if mutate.get("up") == "z":
        import torch

        from motioncraft.skeleton.rest_pose import rest_joints

        pelvis = rest_joints(torch.from_numpy(frames[0, SLICES["betas"]]), dtype=torch.float64)[0].numpy()
        poses[:, 0:3], trans = y_up_to_z_up(frames, pelvis)
    betas = np.zeros(300, dtype=np.float32)
    betas[:NUM_BETAS] = frames[0, SLICES["betas"]]
    arrays: dict[str, Any] = {
        "betas": betas,
        "poses": poses.astype(np.float32),
        "expressions": known.expressions(times) if known.face else np.zeros((num_frames, 100)),
        "trans": trans.astype(np.float64),
        "model": np.array("smplx2020"),
        "gender": np.array("neutral"),
        "mocap_frame_rate": np.array(int(mutate.get("declared_fps", fps)), dtype=np.int32),
    }
    for old, new in dict(mutate.get("rename", {})).items():
        arrays[new] = arrays.pop(old)
    return arrays


def write_beat2_source(
    src: Path,
    sequences: Mapping[str, tuple[KnownMotion, int, str]],
    *,
    words: str = "so today I want to talk about motion",
    mutate: Mapping[str, Any] | None = None,
) -> Path:
    """A BEAT2 release folder: for each ``id -> (known motion, frames, split type)`` the motion npz, a 16 kHz
    wav as long as the motion (plus 0.1 s) and a TextGrid; ``train_test_split.csv`` lists them."""
    rows = []
    for seq_id, (known, frames, split) in sequences.items():
        seconds = frames / 30
        (src / "smplxflame_30").mkdir(parents=True, exist_ok=True)
        np.savez(src / "smplxflame_30" / f"{seq_id}.npz", **beat2_arrays(known, frames, mutate=mutate))
        write_audio(src / "wave16k" / f"{seq_id}.wav", seconds + 0.1, sr=16000, seed=known.seed)
        tokens = words.split()
        step = seconds / (len(tokens) + 1)
        write_textgrid(
            src / "textgrid" / f"{seq_id}.TextGrid",
            [(round(step * (i + 0.5), 3), round(step * (i + 1.4), 3), w) for i, w in enumerate(tokens)],
            round(seconds + 0.1, 3),
        )
        rows.append(f"{seq_id},{split}")
    (src / "train_test_split.csv").write_text("id,type\n" + "\n".join(rows) + "\n")
    return src


# ------------------------------------------------------------------------------------------------ FineDance
def finedance_array(known: KnownMotion, num_frames: int, *, fps: float = 30.0, rot6d: str = "rows") -> np.ndarray:
    """FineDance ``motion/<id>.npy``: ``(N, 315)`` float32, translation then 52 SMPL-H joints x 6D.

    ``rot6d="columns"`` writes the first two columns instead (the wrong convention, for mutation tests).
    """
    frames = known.at(np.arange(num_frames) / fps)
    aa = np.stack([frames[:, joint_dims(j)] for j in SMPLH_JOINTS], axis=1)  # (N, 52, 3)
    six = (
        rot6d_rows(aa)
        if rot6d == "rows"
        else _rotation(aa).as_matrix()[:, :, :2].transpose(0, 2, 1).reshape(*aa.shape[:-1], 6)
    )
    return np.concatenate([frames[:, SLICES["trans"]], six.reshape(num_frames, -1)], axis=1).astype(np.float32)


def write_finedance_source(
    src: Path,
    songs: Mapping[str, tuple[KnownMotion, int, Mapping[str, str]]],
    *,
    fps: float = 30.0,
    rot6d: str = "rows",
    label_keys: Mapping[str, str] | None = None,
) -> Path:
    """A FineDance copy: for each ``id -> (known motion, frames, label)`` with label keys name/style1/style2,
    ``motion/<id>.npy``, a 44.1 kHz stereo ``music_wav/<id>.wav`` (motion length + 0.1 s), ``label_json/<id>.json``.

    ``fps`` other than 30 samples the motion at that rate (FineDance publishes 30; a mutation otherwise);
    ``label_keys`` renames label keys (mutation).
    """
    for seq_id, (known, frames, label) in songs.items():
        (src / "motion").mkdir(parents=True, exist_ok=True)
        np.save(src / "motion" / f"{seq_id}.npy", finedance_array(known, frames, fps=fps, rot6d=rot6d))
        write_audio(src / "music_wav" / f"{seq_id}.wav", frames / fps + 0.1, sr=44100, channels=2, seed=known.seed)
        renamed = {dict(label_keys or {}).get(k, k): v for k, v in {**label, "bpm": 120}.items()}
        (src / "label_json").mkdir(parents=True, exist_ok=True)
        (src / "label_json" / f"{seq_id}.json").write_text(json.dumps(renamed))
    return src
