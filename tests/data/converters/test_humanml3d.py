"""HumanML3D over AMASS SMPL-X: index/caption parsing, frame mapping, Y-up conversion and the build."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from motioncraft.data.converters import humanml3d as h
from motioncraft.data.store import MotionStore, partial_dir_of
from motioncraft.errors import InputFileError
from motioncraft.motion.layout import SLICES
from motioncraft.motion.resample import resampled_length
from motioncraft.skeleton.fk import joint_positions

KIT = "./pose_data/KIT/3/kick_high_left02_poses.npy"
CMU = "./pose_data/CMU/01/01_01_poses.npy"
GONE = "./pose_data/ACCAD/Male1General_c3d/General A1 - Stand_poses.npy"


def make_source(tmp_path: Path, amass_npz) -> Path:
    src = tmp_path / "hml"
    amass = src / "amass"
    amass_npz(amass / "KIT/3/kick_high_left02_stageii.npz", fps=120, frames=400, seed=1)
    amass_npz(amass / "CMU/01/01_01_poses.npz", fps=60, frames=200, seed=2, fps_key="mocap_framerate")
    rows = [
        "source_path,start_frame,end_frame,new_name",
        f"{KIT},20,60,000000.npy",
        f"{CMU},0,40,000001.npy",
        f"{KIT},0,30,M000000.npy",
        f"{GONE},0,50,000002.npy",
        "./pose_data/humanact12/humanact12/P11G01R02F1812T1847A0402.npy,0,-1,000003.npy",
    ]
    (src / "texts").mkdir(parents=True)
    (src / "index.csv").write_text("\n".join(rows) + "\n")
    (src / "texts/000000.txt").write_text(
        "a man kicks with his left leg.#a/DET man/NOUN#0.0#0.0\nhe kicks high#he/PRON kick/VERB#nan#nan\n"
    )
    (src / "texts/000001.txt").write_text("a person walks forward.#a/DET#0.0#0.0\nthen stops.#then/ADV#0.5#1.5\n")
    (src / "texts/000002.txt").write_text("someone stands.#x#0.0#0.0\n")
    (src / "texts/M000000.txt").write_text("mirrored.#x#0.0#0.0\n")
    (src / "train.txt").write_text("000000\nM000000\n000002\n000003\n")
    (src / "val.txt").write_text("")
    (src / "test.txt").write_text("000001\n")
    return src


# ------------------------------------------------------------------------------------------------ parsing
def test_real_index_parses(shared_data):
    path = shared_data / "humanml3d" / "index.csv"
    if not path.is_file():
        pytest.skip(f"real HumanML3D index not available at {path}")
    rows = h.read_index(path)
    assert len(rows) == 14616
    assert rows[0] == h.IndexRow(KIT, 0, 117, "000000", 2)
    amass = Path("/amass")
    non_amass = [r for r in rows if not h.amass_candidates(amass, r.source_path)]
    assert len(non_amass) == 1191 and all(r.dataset == "humanact12" for r in non_amass)
    first = h.amass_candidates(amass, rows[0].source_path)
    assert first == (amass / "KIT/3/kick_high_left02_stageii.npz", amass / "KIT/3/kick_high_left02_poses.npz")
    assert {r.dataset for r in rows} - {"humanact12"} <= set(h.SMPLX_FOLDER_NAMES) | {
        "ACCAD", "BMLhandball", "BMLmovi", "CMU", "EKUT", "HumanEva", "KIT", "SFU", "TotalCapture",
    }  # fmt: skip


def test_real_captions_parse(shared_data):
    path = shared_data / "humanml3d" / "texts" / "000000.txt"
    if not path.is_file():
        pytest.skip(f"real HumanML3D texts not available at {path}")
    caps = h.read_captions(path)
    assert len(caps) == 4 and all(c.whole for c in caps)
    assert caps[0].text == "a man kicks something or someone with his left leg."


def test_smplx_folder_aliases_are_tried_after_the_original_name():
    got = h.amass_candidates(Path("/a"), "./pose_data/BioMotionLab_NTroje/rub001/0000_treadmill_norm_poses.npy")
    assert [str(p) for p in got] == [
        "/a/BioMotionLab_NTroje/rub001/0000_treadmill_norm_stageii.npz",
        "/a/BioMotionLab_NTroje/rub001/0000_treadmill_norm_poses.npz",
        "/a/BMLrub/rub001/0000_treadmill_norm_stageii.npz",
        "/a/BMLrub/rub001/0000_treadmill_norm_poses.npz",
    ]


@pytest.mark.parametrize(
    ("start", "end", "fps", "frames", "dataset", "expected"),
    [
        (20, 60, 120, 1000, "KIT", (120, 360)),  # step 6
        (0, 40, 60, 1000, "CMU", (0, 120)),  # step 3
        (0, 40, 50, 1000, "CMU", (0, 80)),  # HumanML3D's int(50 / 20) = 2
        (0, 40, 60, 1000, "TotalCapture", (60, 180)),  # 1 s trimmed first = 20 frames at "20 fps"
        (10, 20, 120, 1000, "MPI_HDM05", (420, 480)),  # 3 s trimmed
        (0, -1, 120, 100, "KIT", (0, 96)),  # Python slice end on the 17-frame decimated copy
        (50, 500, 120, 400, "KIT", (300, 400)),  # clamped to the file
    ],
)
def test_source_frame_range(start, end, fps, frames, dataset, expected):
    assert h.source_frame_range(start, end, fps, frames, dataset) == expected


def test_caption_format_errors_name_file_and_line(tmp_path):
    bad = tmp_path / "000123.txt"
    bad.write_text("a fine caption#a/DET#0.0#0.0\na caption without any separator\n")
    with pytest.raises(InputFileError, match=r"000123\.txt: line 2 is not a HumanML3D caption"):
        h.read_captions(bad)
    bad.write_text("walks#w#zero#1.0\n")
    with pytest.raises(InputFileError, match="line 1: span time 'zero'"):
        h.read_captions(bad)


# ------------------------------------------------------------------------------------------------ axes
def test_clips_are_turned_once_by_the_amass_reader(amass_npz, tmp_path):
    # the converter has no axis code of its own: load_motion turns AMASS's Z-up into Y-up, once
    from motioncraft.motion.smplx_io import load_motion

    npz = amass_npz(tmp_path / "a.npz", fps=30, frames=8, seed=3)
    row = h.IndexRow("./pose_data/KIT/3/a_poses.npy", 0, 5, "000000", 2)
    motion, _ = h.convert_clip(npz, row)
    expected = load_motion(npz).crop(*h.source_frame_range(0, 5, 30, 8, "KIT"))
    assert torch.equal(motion.data, expected.data)
    joints = joint_positions(motion.data.double())
    assert (joints[:, 15, 1] > joints[:, 0, 1] + 0.2).all()  # head above pelvis in +Y
    assert motion.root_orient.abs().max() < 1e-5  # the fixture's (pi/2, 0, 0) turned to 0 (twice: to -pi/2)


# ------------------------------------------------------------------------------------------------ build
def test_build_fixture(tmp_path, amass_npz, caplog):
    src = make_source(tmp_path, amass_npz)
    with caplog.at_level("WARNING"):
        out = h.build(tmp_path / "ds", src=src, progress=False)
    assert "1 of 3 AMASS SMPL-X files are missing" in caplog.text
    store = MotionStore.open(out)
    assert [s.id for s in store] == ["000000", "000001", "000001@0.5-1.5"]
    kit, cmu, span = store
    assert kit.split == "train" and cmu.split == "test" and span.split == "test"
    assert kit.num_frames == resampled_length(240, 120, 30) == 60
    assert cmu.num_frames == resampled_length(120, 60, 30) == 60
    assert span.num_frames == 30  # frames at 0.5 s .. < 1.5 s
    assert kit.captions == ("a man kicks with his left leg.", "he kicks high")
    assert cmu.captions == ("a person walks forward.",) and span.captions == ("then stops.",)

    present = store.present(0)
    for slot in ("root_orient", "pose_body", "pose_hand", "trans", "betas"):
        assert present[SLICES[slot]].all(), slot
    for slot in ("pose_jaw", "face_expr", "face_shape"):
        assert not present[SLICES[slot]].any(), slot
        assert not store.motion(0)[:, SLICES[slot]].any()

    # 120 -> 30 fps keeps every 4th source frame exactly: output k is source frame 120 + 4k
    src_poses = np.load(src / "amass/KIT/3/kick_high_left02_stageii.npz")["poses"]
    np.testing.assert_array_equal(
        store.motion(0)[:, SLICES["pose_body"]], src_poses[120:360:4, 3:66].astype(np.float32)
    )
    np.testing.assert_allclose(store.motion(2), store.motion(1)[15:45])
    assert np.abs(store.motion(0)[:, SLICES["root_orient"]]).max() < 1e-5  # upright in Y-up

    report = store.manifest["conversion"]
    assert report["counts"] == {
        "missing_amass_files": 1,
        "mirrored_skipped": 1,
        "not_from_amass": 1,
    }
    assert report["missing_amass_files"] == ["ACCAD/Male1General_c3d/General A1 - Stand_stageii.npz"]
    assert any("AMASS" in lic for lic in store.manifest["licences"])
    assert any("MIT" in lic for lic in store.manifest["licences"])
    assert kit.meta["source_fps"] == 120 and kit.meta["source_frames"] == [120, 360]
    assert store.manifest["params"]["amass"] == str((src / "amass").resolve())


def test_missing_sources_are_one_error(tmp_path):
    src = tmp_path / "empty"
    src.mkdir()
    (src / "index.csv").write_text("source_path,start_frame,end_frame,new_name\n")
    with pytest.raises(InputFileError) as err:
        h.build(tmp_path / "ds", src=src, progress=False)
    msg = str(err.value)
    assert "5 missing" in msg
    for name in ("texts/", "train.txt", "val.txt", "test.txt", "amass/"):
        assert name in msg


def test_all_amass_files_missing_is_an_error(tmp_path, amass_npz):
    src = make_source(tmp_path, amass_npz)
    other = tmp_path / "elsewhere"
    other.mkdir()
    with pytest.raises(
        InputFileError, match="none of the HumanML3D clips could be built: 3 AMASS SMPL-X files missing"
    ):
        h.build(tmp_path / "ds", src=src, amass=other, progress=False)
    assert not (tmp_path / "ds").exists()


def test_corrupt_npz_fails_the_build_and_resume_finishes_it(tmp_path, amass_npz):
    src = make_source(tmp_path, amass_npz)
    cmu = src / "amass/CMU/01/01_01_poses.npz"
    good = cmu.read_bytes()
    cmu.write_bytes(good[: len(good) // 2])
    out = tmp_path / "ds"
    with pytest.raises(InputFileError, match="01_01_poses.npz"):
        h.build(out, src=src, progress=False)
    assert not out.exists() and partial_dir_of(out).is_dir()
    with pytest.raises(InputFileError):
        MotionStore.open(out)
    cmu.write_bytes(good)
    h.build(out, src=src, progress=False)
    assert len(MotionStore.open(out)) == 3


def test_bad_caption_file_stops_before_converting(tmp_path, amass_npz):
    src = make_source(tmp_path, amass_npz)
    (src / "texts/000001.txt").write_text("no separator here\n")
    with pytest.raises(InputFileError, match=r"000001\.txt: line 1"):
        h.build(tmp_path / "ds", src=src, progress=False)
    assert not partial_dir_of(tmp_path / "ds").exists()


def test_manifest_report_is_json(tmp_path, amass_npz):
    src = make_source(tmp_path, amass_npz)
    out = h.build(tmp_path / "ds", src=src, progress=False)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["conversion"]["counts"]["mirrored_skipped"] == 1
    assert math.isclose(manifest["counts"]["total"]["frames"], 150)


def test_cli_build(tmp_path, amass_npz, capsys):
    from motioncraft.cli.data import main

    src = make_source(tmp_path, amass_npz)
    moved = tmp_path / "amass_elsewhere"
    (src / "amass").rename(moved)
    (src / "amass").mkdir()  # present but empty: --amass wins
    out = tmp_path / "ds"
    assert main(["build", "humanml3d", "--src", str(src), "--out", str(out), "--amass", str(moved)]) == 0
    assert "built" in capsys.readouterr().out
    assert len(MotionStore.open(out)) == 3
