"""The three converters against their datasets' published layouts, from a known SMPL-X motion.

Each test writes source files in exactly the layout the dataset publishes (key names, shapes, dtypes, axes,
frame rates; HumanML3D's real index rows, caption file and split lists) from a :class:`KnownMotion`, runs the
converter, and compares what it stored with the motion itself: rotations within 1e-5 rad (geodesic angle),
translations within 1e-5 m, frame counts exact. The tolerances cover float32 storage (|values| < 2, so
float32 rounding is below 2.4e-7) and the float64 conversions, with a 40x margin. The ``*_is_detected`` tests
break one thing in the source (an axis, the frame rate, a key name) and check that the comparison or the
converter notices, so a converter with the same mistake could not pass.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motioncraft.data.converters import beat2, finedance, humanml3d
from motioncraft.data.store import MotionStore
from motioncraft.errors import InputFileError
from motioncraft.motion.layout import SLICES
from motioncraft.testing.source_layouts import (
    KnownMotion,
    beat2_arrays,
    write_beat2_source,
    write_finedance_source,
    write_humanml3d_source,
)

ROTATION_TOL = 1e-5  # rad
TRANSLATION_TOL = 1e-5  # m
ROTATIONS = ("root_orient", "pose_body", "pose_hand", "pose_jaw")
LINEAR = ("trans", "face_expr", "betas")


def mismatches(got: np.ndarray, want: np.ndarray, slots: tuple[str, ...]) -> list[str]:
    """What differs between stored and expected ``(F, 322)`` frames in ``slots`` (empty: they agree)."""
    if got.shape != want.shape:
        return [f"frames: {got.shape[0]} stored, {want.shape[0]} expected"]
    out = []
    for slot in slots:
        a, b = got[:, SLICES[slot]].astype(np.float64), want[:, SLICES[slot]]
        if slot in ROTATIONS:
            angle = (Rotation.from_rotvec(a.reshape(-1, 3)).inv() * Rotation.from_rotvec(b.reshape(-1, 3))).magnitude()
            if angle.max() > ROTATION_TOL:
                out.append(f"{slot}: rotations differ by up to {angle.max():.3g} rad")
        elif np.abs(a - b).max() > TRANSLATION_TOL:
            out.append(f"{slot}: values differ by up to {np.abs(a - b).max():.3g}")
    return out


def times_in(start_s: float, stop_s: float, last_s: float) -> np.ndarray:
    """The 30 fps sample times of the interval ``[start_s, stop_s)``, not past ``last_s``."""
    k = np.arange(int(math.ceil((min(stop_s, last_s + 1e-9) - start_s) * 30 + 1e-9)) + 1)
    t = start_s + k / 30
    return t[(t < stop_s - 1e-9) & (t <= last_s + 1e-9)]


# ------------------------------------------------------------------------------------------------ HumanML3D
#: Real index rows (humanml3d/index.csv lines 2, 3, 8, 41, 5176): KIT, a HumanAct12 row (not AMASS), Eyes Japan
#: (3 s trimmed first), and two clips of one BMLrub file (folder renamed in AMASS's SMPL-X release).
HML_IDS = ("000000", "000001", "000006", "000039", "005174")
#: fixture frame rates of the AMASS files (AMASS ships 60, 100, 120, 250 fps captures)
HML_FILES = {
    "KIT/3/kick_high_left02_stageii.npz": (KnownMotion(seed=1, face=False), 120.0, 760),
    "EyesJapanDataset/hamada/pose-06-hangon-hamada_stageii.npz": (KnownMotion(seed=2, face=False), 60.0, 800),
    "BMLrub/rub110/0001_treadmill_fast_stageii.npz": (KnownMotion(seed=3, face=False), 120.0, 2950),
}
HML_MOTION_OF = {
    "000000": "KIT/3/kick_high_left02_stageii.npz",
    "000006": "EyesJapanDataset/hamada/pose-06-hangon-hamada_stageii.npz",
    "000039": "BMLrub/rub110/0001_treadmill_fast_stageii.npz",
    "005174": "BMLrub/rub110/0001_treadmill_fast_stageii.npz",
}
HML_TRIM_S = {"000006": 3.0}  # HumanML3D's motion_representation script cuts Eyes_Japan_Dataset's first 3 s


def real_hml(shared_data: Path) -> tuple[dict[str, str], str, dict[str, str]]:
    """(id -> real index row, the real texts/000000.txt, id -> real split) for :data:`HML_IDS` and their M twins."""
    root = shared_data / "humanml3d"
    needed = [root / "index.csv", root / "texts" / "000000.txt", *(root / f"{s}.txt" for s in ("train", "val", "test"))]
    if not all(p.is_file() for p in needed):
        pytest.skip("real HumanML3D index/texts/splits not available")
    rows = {}
    with open(root / "index.csv", encoding="utf-8") as fh:
        for rec in csv.DictReader(fh):
            seq_id = Path(rec["new_name"]).stem
            if seq_id in HML_IDS:
                rows[seq_id] = f"{rec['source_path']},{rec['start_frame']},{rec['end_frame']},{rec['new_name']}"
    splits = {}
    for split in ("train", "val", "test"):
        for line in (root / f"{split}.txt").read_text().split():
            if line in HML_IDS or line.removeprefix("M") in HML_IDS:
                splits[line] = split
    return rows, (root / "texts" / "000000.txt").read_text(encoding="utf-8"), splits


def hml_source(tmp_path: Path, shared_data: Path, mutate=None) -> tuple[Path, dict[str, tuple[int, int]]]:
    rows, text0, splits = real_hml(shared_data)
    texts = {
        "000000": text0,
        "M000000": text0.replace("left", "right"),  # HumanML3D's mirrored twin (no index row of its own)
        "000001": "a person waves.#a/DET#0.0#0.0\n",
        "000006": "a person hangs on.#x#0.0#0.0\nthen lets go.#x#2.0#4.0\n",
        "000039": "a person runs on a treadmill.#x#0.0#0.0\n",
        "005174": "someone jogs in place.#x#0.0#0.0\n",
    }
    by_split: dict[str, list[str]] = {}
    for seq_id, split in sorted(splits.items()):
        by_split.setdefault(split, []).append(seq_id)
    src = write_humanml3d_source(
        tmp_path / "hml", [rows[i] for i in HML_IDS], texts, by_split, HML_FILES, mutate=mutate
    )
    ranges = {i: tuple(int(v) for v in rows[i].split(",")[1:3]) for i in HML_IDS}
    return src, ranges


def hml_expected(
    seq_id: str, ranges: dict[str, tuple[int, int]], span: tuple[float, float] | None = None
) -> np.ndarray:
    """The clip HumanML3D's index row means: seconds [start/20, end/20) of the 20 fps copy after the trim."""
    known, fps, frames = HML_FILES[HML_MOTION_OF[seq_id]]
    start, end = ranges[seq_id]
    trim = HML_TRIM_S.get(seq_id, 0.0)
    t = times_in(start / 20 + trim, end / 20 + trim, (frames - 1) / fps)
    if span is not None:
        t = t[(t - t[0] >= span[0] - 1e-9) & (t - t[0] < span[1] - 1e-9)]
    return known.at(t)


def test_humanml3d_round_trip_against_the_published_layout(tmp_path, shared_data):
    src, ranges = hml_source(tmp_path, shared_data)
    store = MotionStore.open(humanml3d.build(tmp_path / "ds", src=src, progress=False))
    ids = [s.id for s in store]
    assert ids == ["000000", "000006", "000006@2-4", "000039", "005174"]  # no M twin, no HumanAct12 row
    assert store.manifest["conversion"]["counts"] == {"not_from_amass": 1}
    slots = ("root_orient", "pose_body", "pose_hand", "trans", "betas")
    for seq_id in ("000000", "000006", "000039", "005174"):
        found = mismatches(store.motion(store.index_of(seq_id)), hml_expected(seq_id, ranges), slots)
        assert not found, (seq_id, found)
    span = store.motion(store.index_of("000006@2-4"))
    found = mismatches(span, hml_expected("000006", ranges, span=(2.0, 4.0)), slots)
    assert not found, found
    assert len(span) == 60
    first = store[store.index_of("000000")]
    assert first.num_frames == 176  # 117 frames at 20 fps = 5.85 s -> 176 frames at 30 fps
    assert first.captions[0].startswith("a man kicks something or someone with his left leg")
    assert len(first.captions) == 4
    present = store.present(0)
    assert not present[SLICES["pose_jaw"]].any() and not present[SLICES["face_expr"]].any()


@pytest.mark.parametrize(
    "mutate, problem",
    [
        ({"up": "y"}, "root_orient"),  # the file left in a Y-up world
        ({"declared_fps": 60.0}, "root_orient"),  # 120 fps samples declared as 60 fps: other frames
        ({"rename": {"mocap_frame_rate": "fps"}}, "error"),  # the frame-rate key under another name
    ],
    ids=["axis", "frame-rate", "key-name"],
)
def test_humanml3d_wrong_axis_rate_or_key_is_detected(tmp_path, shared_data, mutate, problem):
    src, ranges = hml_source(tmp_path, shared_data, mutate=mutate)
    try:
        store = MotionStore.open(humanml3d.build(tmp_path / "ds", src=src, progress=False))
    except InputFileError as exc:
        assert problem == "error", exc
        assert "mocap_frame_rate" in str(exc)
        return
    found = mismatches(store.motion(0), hml_expected("000000", ranges), ("root_orient", "trans"))
    assert any(m.startswith(problem) for m in found), found


# ------------------------------------------------------------------------------------------------ BEAT2
BEAT2_SEQ = {"2_scott_0_1_1": (KnownMotion(seed=4), 150, "train"), "2_scott_0_2_2": (KnownMotion(seed=5), 96, "test")}


def test_beat2_writer_matches_the_real_sample_layout(shared_data):
    real = shared_data / "beat2" / "smplxflame_30" / "2_scott_0_1_1.npz"
    if not real.is_file():
        pytest.skip("real BEAT2 sample not available")
    ours = beat2_arrays(KnownMotion(), 12)
    with np.load(real, allow_pickle=False) as z:
        layout = {k: (z[k].dtype, z[k].ndim, z[k].shape[1:] if z[k].ndim > 1 else z[k].shape) for k in z.files}
    assert layout == {k: (v.dtype, v.ndim, v.shape[1:] if v.ndim > 1 else v.shape) for k, v in ours.items()}


def test_beat2_round_trip_against_the_published_layout(tmp_path):
    src = write_beat2_source(tmp_path / "beat2", BEAT2_SEQ)
    store = MotionStore.open(beat2.build(tmp_path / "ds", src=src, progress=False))
    assert [(s.id, s.split) for s in store] == [("2_scott_0_1_1", "train"), ("2_scott_0_2_2", "test")]
    for info in store:
        known, frames, _ = BEAT2_SEQ[info.id]
        want = known.at(np.arange(frames) / 30)
        found = mismatches(store.motion(info), want, (*ROTATIONS, "trans", "face_expr"))
        assert not found, (info.id, found)
        assert not store.present(info)[SLICES["betas"]].any()  # zeroed as the authors did; kept in meta
        np.testing.assert_allclose(info.meta["betas"], want[0, SLICES["betas"]], atol=1e-6)
        assert info.captions == (
            "A person is giving a speech, and the content is so today I want to talk about motion.",
        )
        assert store.features(info, "speech").shape[0] == pytest.approx(
            frames / 30 * store.modalities["speech"].rate, abs=1
        )


@pytest.mark.parametrize(
    "mutate, problem",
    [
        ({"up": "z"}, "root_orient"),
        ({"declared_fps": 60}, "frames"),
        ({"rename": {"expressions": "expression"}}, "error"),
    ],
    ids=["axis", "frame-rate", "key-name"],
)
def test_beat2_wrong_axis_rate_or_key_is_detected(tmp_path, mutate, problem):
    seq = {"2_scott_0_1_1": BEAT2_SEQ["2_scott_0_1_1"]}
    src = write_beat2_source(tmp_path / "beat2", seq, mutate=mutate)
    try:
        store = MotionStore.open(beat2.build(tmp_path / "ds", src=src, progress=False))
    except InputFileError as exc:
        assert problem == "error", exc
        assert "expressions" in str(exc)
        return
    known, frames, _ = seq["2_scott_0_1_1"]
    found = mismatches(store.motion(0), known.at(np.arange(frames) / 30), ("root_orient", "trans"))
    assert any(m.startswith(problem) for m in found), found


# ------------------------------------------------------------------------------------------------ FineDance
SMPLH = KnownMotion(seed=6, face=False, jaw=False, betas=False)  # what SMPL-H data can hold
FD_SONGS = {
    "001": (SMPLH, 150, {"name": "Wildfire", "style1": "Popping", "style2": "Street"}),
    "063": (
        KnownMotion(seed=7, face=False, jaw=False, betas=False),
        120,
        {"name": "x", "style1": "Jazz", "style2": "Modern"},
    ),
    "116": (SMPLH, 90, {"name": "y", "style1": "Dai", "style2": "Folk"}),  # on FineDance's ignore list
}


def test_finedance_round_trip_against_the_published_layout(tmp_path):
    src = write_finedance_source(tmp_path / "fd", FD_SONGS)
    store = MotionStore.open(finedance.build(tmp_path / "ds", src=src, ground=False, progress=False))
    assert [(s.id, s.split) for s in store] == [("001", "train"), ("063", "test")]  # the cross-genre split
    for info in store:
        known, frames, label = FD_SONGS[info.id]
        found = mismatches(store.motion(info), known.at(np.arange(frames) / 30), (*ROTATIONS[:3], "trans"))
        assert not found, (info.id, found)
        assert info.captions == (
            f"A dancer is performing a {label['style1']} dance in the {label['style2']} style to the rhythm of the "
            f"{label['name']} song.",
        )
    present = store.present(0)
    assert present[SLICES["pose_hand"]].all() and not present[SLICES["pose_jaw"]].any()
    assert not present[SLICES["betas"]].any() and not present[SLICES["face_expr"]].any()

    grounded = MotionStore.open(finedance.build(tmp_path / "ds-ground", src=src, progress=False))
    shift = grounded.motion(0)[:, SLICES["trans"]] - store.motion(0)[:, SLICES["trans"]]
    np.testing.assert_allclose(shift - shift[0], 0, atol=1e-6)  # grounding moves the whole dance up, nothing else
    assert shift[0, 0] == 0 and shift[0, 2] == 0 and shift[0, 1] != 0


@pytest.mark.parametrize(
    "change, problem",
    [
        ({"rot6d": "columns"}, "pose_body"),
        ({"fps": 60.0}, "error:audio"),
        ({"label_keys": {"style1": "genre"}}, "error:style1"),
    ],
    ids=["axis-convention", "frame-rate", "key-name"],
)
def test_finedance_wrong_6d_rate_or_key_is_detected(tmp_path, change, problem):
    songs = {"001": FD_SONGS["001"]}
    src = write_finedance_source(tmp_path / "fd", songs, **change)
    try:
        store = MotionStore.open(finedance.build(tmp_path / "ds", src=src, ground=False, progress=False))
    except InputFileError as exc:
        assert problem.startswith("error:") and problem.removeprefix("error:") in str(exc), exc
        return
    found = mismatches(store.motion(0), SMPLH.at(np.arange(150) / 30), ("pose_body", "trans"))
    assert any(m.startswith(problem) for m in found), found
