"""FineDance: 6D (rows) decoding proven by round trip and FK, SMPL-H -> SMPL-X mapping, labels, split, build."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from motioncraft.data.converters import finedance as fd
from motioncraft.data.converters.smplh import SMPLH_TO_SMPLX, smplh_to_mcbench
from motioncraft.data.store import MotionStore
from motioncraft.errors import InputFileError
from motioncraft.geometry.rotations import axis_angle_to_matrix, axis_angle_to_rot6d, rot6d_to_axis_angle
from motioncraft.motion.layout import SLICES, joint_dims
from motioncraft.skeleton.contact import floor_height
from motioncraft.skeleton.fk import joint_positions, motion_forward_kinematics
from motioncraft.skeleton.rest_pose import rest_stature

LEFT_KNEE, LEFT_ANKLE, RIGHT_KNEE, RIGHT_ANKLE = 4, 7, 5, 8
FRAMES = 60


def known_poses(frames: int = FRAMES, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """SMPL-H axis-angle ``(F, 52, 3)``: a dancer turning on the spot with the left knee bent, and its trans."""
    rng = np.random.default_rng(seed)
    aa = torch.from_numpy(rng.normal(scale=0.05, size=(frames, 52, 3)))
    aa[:, 0] = torch.stack([torch.zeros(frames), torch.linspace(0, 2.5, frames), torch.zeros(frames)], -1)
    aa[:, LEFT_KNEE] = torch.tensor([1.2, 0.0, 0.0])  # flexion: the shin swings backwards
    aa[:, 22:] = torch.from_numpy(rng.normal(scale=0.3, size=(frames, 30, 3)))  # fingers
    trans = torch.zeros(frames, 3, dtype=torch.float64)
    trans[:, 0] = torch.linspace(0, 0.5, frames)
    trans[:, 1] = -1.2  # FineDance's raw heights are not grounded
    return aa, trans


def finedance_array(aa: torch.Tensor, trans: torch.Tensor) -> np.ndarray:
    """FineDance's file layout, 6D by PyTorch3D's matrix_to_rotation_6d (first two rows)."""
    rot6d = axis_angle_to_rot6d(aa, convention="rows")
    return torch.cat([trans, rot6d.flatten(1)], dim=1).numpy().astype(np.float32)


def write_song(src: Path, wav, seq_id: str, *, seed: int, genre: str = "Popping", style: str = "Street") -> None:
    aa, trans = known_poses(seed=seed)
    (src / fd.MOTION_DIR).mkdir(parents=True, exist_ok=True)
    np.save(src / fd.MOTION_DIR / f"{seq_id}.npy", finedance_array(aa, trans))
    wav(src / fd.AUDIO_DIR / f"{seq_id}.wav", FRAMES / 30 + 0.05, sr=22050, seed=seed)
    (src / fd.LABEL_DIR).mkdir(parents=True, exist_ok=True)
    label = {"name": f"song{seq_id}", "style1": genre, "style2": style, "bpm": 120}
    (src / fd.LABEL_DIR / f"{seq_id}.json").write_text(json.dumps(label))


@pytest.fixture
def source(tmp_path, wav) -> Path:
    src = tmp_path / "finedance"
    write_song(src, wav, "001", seed=1)
    write_song(src, wav, "063", seed=2, genre="Korean", style="Modern")  # a cross-genre test song
    write_song(src, wav, "116", seed=3)  # on FineDance's ignore list
    return src


# ------------------------------------------------------------------------------------------------ rotations
def test_rows_convention_round_trip():
    aa, trans = known_poses()
    rot, t = fd.decode_motion(finedance_array(aa, trans))
    torch.testing.assert_close(axis_angle_to_matrix(rot), axis_angle_to_matrix(aa), atol=1e-5, rtol=0)
    torch.testing.assert_close(t, trans, atol=1e-6, rtol=0)


def test_fk_knee_bends_backwards_and_a_column_reading_would_flip_it():
    aa, trans = known_poses()
    stored = finedance_array(aa, trans)
    rot, t = fd.decode_motion(stored)
    fk = motion_forward_kinematics(smplh_to_mcbench(rot, t)[0], betas_from_motion=False)
    truth = joint_positions(smplh_to_mcbench(aa, trans)[0], betas_from_motion=False)
    torch.testing.assert_close(fk.positions, truth, atol=1e-4, rtol=0)

    def shin_backwards(out) -> torch.Tensor:
        """Ankle behind its knee along the body's own facing direction (+Z of the pelvis)."""
        facing = out.rotations[:, 0, :, 2]
        return ((out.positions[:, LEFT_ANKLE] - out.positions[:, LEFT_KNEE]) * facing).sum(-1) < -0.2

    assert shin_backwards(fk).all()
    rot6d = torch.from_numpy(stored[:, 3:].astype(np.float64)).reshape(-1, 52, 6)
    wrong = rot6d_to_axis_angle(rot6d, convention="columns")
    flipped = motion_forward_kinematics(smplh_to_mcbench(wrong, trans)[0], betas_from_motion=False)
    assert not shin_backwards(flipped).any()  # the inverse rotation swings the shin forwards


def test_smplh_joints_land_in_their_smplx_slots():
    aa = torch.zeros(2, 52, 3)
    for j in range(52):
        aa[:, j] = torch.tensor([j + 1.0, 0.0, 0.0]) / 100
    data, present = smplh_to_mcbench(aa, torch.ones(2, 3))
    for j, x in enumerate(SMPLH_TO_SMPLX):
        assert data[0, joint_dims(x)].tolist() == pytest.approx([(j + 1) / 100, 0.0, 0.0])
    assert SMPLH_TO_SMPLX[21] == 21 and SMPLH_TO_SMPLX[22] == 25 and SMPLH_TO_SMPLX[51] == 54
    assert not data[:, SLICES["pose_jaw"]].any()
    assert present[SLICES["pose_hand"]].all() and not present[SLICES["pose_jaw"]].any()
    assert not present[SLICES["betas"]].any() and not present[SLICES["face_expr"]].any()


def test_grounding_puts_the_soles_on_the_floor(source):
    data, _, meta = fd.convert_motion(source / fd.MOTION_DIR / "001.npy")
    joints = joint_positions(torch.from_numpy(data).double(), betas_from_motion=False)
    toe_above_sole = joints.new_tensor(-1.2840) - rest_stature(dtype=torch.float64).sole  # neutral toe joint y
    assert float(floor_height(joints)) == pytest.approx(float(toe_above_sole), abs=1e-4)
    assert meta["ground_offset_m"] > 1.0
    raw, _, _ = fd.convert_motion(source / fd.MOTION_DIR / "001.npy", ground=False)
    np.testing.assert_allclose(raw[:, SLICES["trans"]][:, 1], -1.2, atol=1e-6)


# ------------------------------------------------------------------------------------------------ build
def test_build_fixture(source, tmp_path):
    store = MotionStore.open(fd.build(tmp_path / "ds", src=source, progress=False))
    assert [(s.id, s.split) for s in store] == [("001", "train"), ("063", "test")]
    s001, s063 = store
    assert s001.num_frames == FRAMES and "cropped_frames" not in s001.meta
    assert s063.captions == (
        "A dancer is performing a Korean dance in the Modern style to the rhythm of the song063 song.",
    )
    assert s001.meta["genre"] == "Popping" and s001.meta["song"] == "song001"
    feats = store.features(0, "music")
    assert feats.shape == (FRAMES, 35)
    present = store.present(0)
    for slot in ("root_orient", "pose_body", "pose_hand", "trans"):
        assert present[SLICES[slot]].all(), slot
    for slot in ("pose_jaw", "face_expr", "face_shape", "betas"):
        assert not present[SLICES[slot]].any(), slot
    aa, _ = known_poses(seed=1)
    stored = torch.from_numpy(np.array(store.motion(0)[:, SLICES["pose_hand"]])).unflatten(-1, (30, 3))
    torch.testing.assert_close(
        axis_angle_to_matrix(stored.double()), axis_angle_to_matrix(aa[:, 22:]), atol=1e-5, rtol=0
    )
    assert store.manifest["conversion"]["ignored_by_split"] == ["116"]
    assert store.manifest["conversion"]["counts"]["test_songs_missing"] == 17
    assert "FineDance terms" in store.manifest["licences"][0]


def test_cross_genre_split_has_18_test_songs():
    test, ignored = fd.cross_genre_split()
    assert len(test) == 18 and not set(test) & ignored
    assert {"120", "130"} <= ignored and "063" in test


def test_trim_start(source, tmp_path):
    store = MotionStore.open(fd.build(tmp_path / "ds", src=source, trim_start=0.5, copy_audio=True, progress=False))
    assert store[0].num_frames == FRAMES - 15
    assert store.features(0, "music").shape[0] == FRAMES - 15
    import soundfile as sf

    info = sf.info(str(store.audio_path(0)))
    assert info.duration == pytest.approx((FRAMES - 15) / 30, abs=1e-3)


def test_labels_and_split_overrides(source, tmp_path):
    labels = tmp_path / "labels.csv"
    labels.write_text("id,genre,style,song\n1,Jazz,Classic,Blue\n63,Hiphop,Old School,Beat\n116,Ballet,Court,Swan\n")
    split = tmp_path / "split.json"
    split.write_text(json.dumps({"val": ["001"], "test": ["116"], "ignore": ["063"]}))
    store = MotionStore.open(fd.build(tmp_path / "ds", src=source, labels=labels, split_file=split, progress=False))
    assert [(s.id, s.split) for s in store] == [("001", "val"), ("116", "test")]
    assert store[0].captions == (
        "A dancer is performing a Jazz dance in the Classic style to the rhythm of the Blue song.",
    )


# ------------------------------------------------------------------------------------------------ bad inputs
def test_missing_files_are_one_error(source, tmp_path):
    (source / fd.AUDIO_DIR / "001.wav").unlink()
    (source / fd.LABEL_DIR / "063.json").unlink()
    with pytest.raises(InputFileError, match=r"2 missing: music_wav/001\.wav, label_json/063\.json"):
        fd.build(tmp_path / "ds", src=source, progress=False)


def test_missing_folders_are_one_error(tmp_path):
    (tmp_path / "src").mkdir()
    with pytest.raises(InputFileError, match="3 missing: motion/, music_wav/, label_json/"):
        fd.build(tmp_path / "ds", src=tmp_path / "src", progress=False)


def test_bad_motion_and_label_files(source, tmp_path):
    np.save(source / fd.MOTION_DIR / "001.npy", np.zeros((10, 319), dtype=np.float32))
    with pytest.raises(InputFileError, match=r"001\.npy: has shape \(10, 319\).*319-value feature file"):
        fd.build(tmp_path / "ds", src=source, progress=False)
    assert not (tmp_path / "ds").exists()
    (source / fd.LABEL_DIR / "063.json").write_text('{"name": "x", "style1": "Pop"}')
    with pytest.raises(InputFileError, match=r"063\.json: 'style2' is missing"):
        fd.read_label_json(source / fd.LABEL_DIR / "063.json")
    (source / fd.MOTION_DIR / "001.npy").write_text("not numpy")
    with pytest.raises(InputFileError, match=r"001\.npy: cannot be read"):
        fd.load_finedance_motion(source / fd.MOTION_DIR / "001.npy")


def test_short_music_is_an_error(source, tmp_path, wav):
    wav(source / fd.AUDIO_DIR / "001.wav", 1.0, sr=22050)
    with pytest.raises(InputFileError, match=r"001\.wav: audio is 1\.00 s but its motion 001\.npy is 2\.00 s"):
        fd.build(tmp_path / "ds", src=source, progress=False)
