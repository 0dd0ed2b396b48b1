"""``motioncraft data build folder``: a folder of AMASS/BEAT2/mc npz and SMPL-X BVH files becomes a dataset.

The folder's files are written from known motions (``motioncraft.testing.source_layouts``); the stored
motions are compared with them (rotations within 1e-5 rad, translations within 1e-5 m: float32 storage of
values below 2 rounds by < 2.4e-7, BVH text keeps 6 decimals of degrees, ~2e-8 rad, and of metres).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from motioncraft.cli.errors import run_guarded
from motioncraft.cli.main import dispatch
from motioncraft.data.converters import folder
from motioncraft.data.store import MotionStore, partial_dir_of
from motioncraft.errors import InputFileError
from motioncraft.export.bvh import write_bvh
from motioncraft.motion.layout import SLICES
from motioncraft.motion.motion import Motion
from motioncraft.testing.source_layouts import KnownMotion, beat2_arrays, write_amass_stageii, write_audio

BODY = KnownMotion(seed=11, face=False)


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    ra, rb = (Rotation.from_rotvec(np.asarray(x, np.float64).reshape(-1, 3)) for x in (a, b))
    return float((ra.inv() * rb).magnitude().max())


def _assert_same(got: np.ndarray, want: np.ndarray, slots=("root_orient", "pose_body", "pose_hand", "trans")):
    assert got.shape == want.shape
    for slot in slots:
        a, b = got[:, SLICES[slot]], want[:, SLICES[slot]]
        if slot == "trans":
            assert np.abs(a - b).max() < 1e-5, slot
        else:
            assert _angle(a, b) < 1e-5, slot


def own_folder(root: Path) -> Path:
    """3 AMASS npz (120 fps, Z up), 2 BEAT2 npz with wav, 1 SMPL-X BVH (60 fps), captions as .txt and csv."""
    for i in range(3):
        write_amass_stageii(
            root / "amass" / f"walk_{i}_stageii.npz", KnownMotion(seed=i, face=False), 120.0, 240 + 40 * i
        )
        (root / "amass" / f"walk_{i}_stageii.txt").write_text(f"a person walks number {i}\n\nsomeone strolls {i}\n")
    (root / "talks").mkdir()
    for i in range(2):
        np.savez(root / "talks" / f"talk_{i}.npz", **beat2_arrays(KnownMotion(seed=10 + i), 90))
        write_audio(root / "talks" / f"talk_{i}.wav", 3.1, seed=i)
    frames = torch.from_numpy(BODY.at(np.arange(120) / 60.0)).float()
    write_bvh(Motion(frames, 60.0), root / "bvh" / "wave.bvh")
    (root / "captions.csv").write_text(
        "file,caption\ntalks/talk_0,a person gives a talk\ntalks/talk_1.npz,a person speaks\nbvh/wave.bvh,a person waves\n"
    )
    return root


def data_cli(*args: str) -> int:
    return run_guarded(dispatch, ["data", *args])


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> tuple[Path, Path]:
    tmp = tmp_path_factory.mktemp("folder")
    src = own_folder(tmp / "mine")
    assert data_cli("build", "folder", "--src", str(src), "--out", str(tmp / "ds"), "--audio-modality", "speech",
                    "--no-progress") == 0  # fmt: skip
    return src, tmp / "ds"


def test_builds_every_convention_with_captions_audio_and_splits(built):
    src, out = built
    store = MotionStore.open(out)
    assert [s.id for s in store] == [
        "amass/walk_0_stageii", "amass/walk_1_stageii", "amass/walk_2_stageii", "bvh/wave", "talks/talk_0", "talks/talk_1",
    ]  # fmt: skip
    assert sorted(s.split for s in store) == ["test", "train", "train", "train", "train", "val"]  # 80/10/10 of 6
    by_id = {s.id: s for s in store}
    assert by_id["amass/walk_1_stageii"].captions == ("a person walks number 1", "someone strolls 1")
    assert by_id["talks/talk_1"].captions == ("a person speaks",)
    assert by_id["bvh/wave"].captions == ("a person waves",)

    for i in range(3):  # Z-up AMASS at 120 fps -> Y-up 30 fps, every 4th frame
        info = by_id[f"amass/walk_{i}_stageii"]
        n = 240 + 40 * i
        _assert_same(store.motion(info), KnownMotion(seed=i, face=False).at(np.arange(0, n, 4) / 120.0))
        present = store.present(info)
        assert not present[SLICES["pose_jaw"]].any() and not present[SLICES["face_expr"]].any()
        assert present[SLICES["pose_hand"]].all() and present[SLICES["betas"]].all()
    for i in range(2):  # BEAT2 at 30 fps with its face and speech features
        info = by_id[f"talks/talk_{i}"]
        want = KnownMotion(seed=10 + i).at(np.arange(90) / 30)
        _assert_same(store.motion(info), want, ("root_orient", "pose_body", "pose_jaw", "trans"))
        np.testing.assert_allclose(store.motion(info)[:, SLICES["face_expr"]], want[:, SLICES["face_expr"]], atol=1e-5)
        assert store.present(info)[SLICES["face_expr"]].all()
        assert store.features(info, "speech").shape == (90, 2)
    wave = by_id["bvh/wave"]  # BVH at 60 fps -> 30 fps, betas fitted to its bone offsets
    want = BODY.at(np.arange(0, 120, 2) / 60.0)
    _assert_same(store.motion(wave), want)
    np.testing.assert_allclose(store.motion(wave)[0, SLICES["betas"]], want[0, SLICES["betas"]], atol=2e-3)
    assert wave.meta["file"] == "bvh/wave.bvh" and wave.meta["source_fps"] == 60.0
    assert by_id["talks/talk_0"].meta["convention"] == "beat2"
    assert store.manifest["params"]["audio_modality"] == "speech"
    assert store.modalities["speech"].rate == 30.0


def test_the_readmes_own_data_commands_work_as_written(built, tmp_path, capsys):
    """README "Train on your own motions": build (above), info, fit t2m, generate, fit the speech branch, generate."""
    from motioncraft.cli.train import run

    _, out = built
    assert data_cli("info", str(out)) == 0
    text = capsys.readouterr().out
    assert "6" in text and "speech" in text and "a person walks number 0" in text
    t2m, s2g = tmp_path / "my-t2m", tmp_path / "my-s2g"
    small = ["trainer.max_steps=2", "trainer.val_check_interval=2"]
    assert run("fit", ["--recipe", "t2m/quickstart-synth", f"data.data_dir={out}", f"trainer.default_root_dir={t2m}",
                       "data.batch_size=2", *small]) == 0  # fmt: skip
    assert (t2m / "model" / "model.safetensors").is_file()
    wave = tmp_path / "my_wave"
    generate = ["generate", "--model", str(t2m / "model"), "--seconds", "1", "--steps", "2", "--device", "cpu"]
    assert run_guarded(dispatch, [*generate, "--text", "a person waves", "--out", str(wave)]) == 0
    assert Motion.load(wave / "motion.npz").num_frames == 30

    # the talks carry speech features; the branch trains on the backbone above and speaks with it
    assert run("fit", ["--recipe", "s2g-synth", f"data.data_dir={out}", f"model.backbone={t2m / 'model'}",
                       f"trainer.default_root_dir={s2g}", "data.batch_size=2", *small]) == 0  # fmt: skip
    assert (s2g / "branch" / "branch.json").is_file()
    talk = tmp_path / "my_talk"
    write_audio(tmp_path / "hello.wav", 1.5, seed=3)
    assert run_guarded(dispatch, [*generate[:1], "--model", str(t2m / "model"), "--branch", str(s2g / "branch"),
                                  "--speech", str(tmp_path / "hello.wav"), "--steps", "2", "--device", "cpu",
                                  "--out", str(talk)]) == 0  # fmt: skip
    assert abs(Motion.load(talk / "motion.npz").num_frames - 45) <= 1


def test_a_corrupt_file_stops_the_build_naming_it_or_is_skipped_and_listed(tmp_path, capsys):
    src = tmp_path / "mine"
    write_amass_stageii(src / "good.npz", BODY, 30.0, 60)
    write_amass_stageii(src / "nested" / "later.npz", BODY, 30.0, 60)
    (src / "later_broken.npz").write_bytes(b"PK\x03\x04 truncated")
    out = tmp_path / "ds"
    assert data_cli("build", "folder", "--src", str(src), "--out", str(out), "--no-progress") == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "later_broken.npz" in err and "error:" in err
    assert not out.exists() and partial_dir_of(out).is_dir()  # what was built is kept for resuming

    assert data_cli("build", "folder", "--src", str(src), "--out", str(out), "--no-progress", "--skip-bad") == 0
    printed = capsys.readouterr().out
    assert "bad files: 1" in printed and "later_broken.npz" in printed
    store = MotionStore.open(out)
    assert [s.id for s in store] == ["good", "nested/later"]
    assert store.manifest["conversion"]["bad_files"][0].startswith("later_broken.npz: ")


def test_bvh_of_another_skeleton_is_refused_with_a_message_that_says_so(tmp_path, shared_data, capsys):
    cmu = shared_data / "cmu" / "01_01.bvh"
    if not cmu.is_file():
        pytest.skip("real CMU BVH not available")
    src = tmp_path / "mine"
    src.mkdir()
    (src / "01_01.bvh").symlink_to(cmu.resolve())
    write_amass_stageii(src / "ok.npz", BODY, 30.0, 60)
    with pytest.raises(InputFileError, match="01_01.bvh: is a BVH of another skeleton .*not SMPL-X"):
        folder.build(tmp_path / "ds", src=src, progress=False)
    store = MotionStore.open(folder.build(tmp_path / "ds", src=src, progress=False, skip_bad=True))
    assert [s.id for s in store] == ["ok"]
    assert "not SMPL-X" in store.manifest["conversion"]["bad_files"][0]


def test_split_lists_decide_and_unlisted_files_are_skipped(tmp_path):
    src = tmp_path / "mine"
    for name in ("a", "b", "sub/c", "d"):
        write_amass_stageii(src / f"{name}.npz", BODY, 30.0, 45)
    (src / "train.txt").write_text("a\nsub/c.npz\n")
    (src / "test.txt").write_text("b\nghost\n")
    store = MotionStore.open(folder.build(tmp_path / "ds", src=src, progress=False))
    assert {s.id: s.split for s in store} == {"a": "train", "b": "test", "sub/c": "train"}
    report = store.manifest["conversion"]
    assert report["not_in_any_split"] == ["d.npz"] and report["split_entries_without_motion"] == ["ghost"]
    assert report["without_captions"] == ["a", "b", "sub/c"]


def test_random_splits_are_seeded_80_10_10_by_file():
    ids = [f"m{i:02d}" for i in range(20)]
    split = folder.random_splits(ids, seed=0)
    assert sorted(split.values()).count("val") == 2 and sorted(split.values()).count("test") == 2
    assert folder.random_splits(ids, seed=0) == split
    assert folder.random_splits(ids, seed=1) != split


def test_an_interrupted_build_resumes_without_converting_again(tmp_path, monkeypatch):
    src = tmp_path / "mine"
    for i in range(4):
        write_amass_stageii(src / f"m{i}.npz", KnownMotion(seed=i, face=False), 30.0, 45)
    calls: list[str] = []
    original = folder.convert

    def interrupt_third(entry, *args, **kwargs):
        calls.append(entry.id)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return original(entry, *args, **kwargs)

    monkeypatch.setattr(folder, "convert", interrupt_third)
    with pytest.raises(KeyboardInterrupt):
        folder.build(tmp_path / "ds", src=src, progress=False)
    calls.clear()
    monkeypatch.setattr(folder, "convert", lambda entry, *a, **k: calls.append(entry.id) or original(entry, *a, **k))
    store = MotionStore.open(folder.build(tmp_path / "ds", src=src, progress=False))
    assert calls == ["m2", "m3"] and len(store) == 4


def test_folder_problems_are_one_line_errors(tmp_path):
    src = tmp_path / "mine"
    write_amass_stageii(src / "a.npz", BODY, 30.0, 45)
    frames = torch.from_numpy(BODY.at(np.arange(45) / 30.0)).float()
    write_bvh(Motion(frames, 30.0), src / "a.bvh")
    with pytest.raises(InputFileError, match="two motion files for one sequence"):
        folder.build(tmp_path / "ds", src=src, progress=False)
    (src / "a.bvh").unlink()
    (src / "captions.csv").write_text("name,text\na,hello\n")
    with pytest.raises(InputFileError, match="columns file,caption"):
        folder.build(tmp_path / "ds", src=src, progress=False)
    (src / "captions.csv").unlink()
    from motioncraft.errors import PluginError

    with pytest.raises(PluginError, match="nosuch"):
        folder.build(tmp_path / "ds", src=src, progress=False, audio_modality="nosuch")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputFileError, match="no motion files"):
        folder.build(tmp_path / "ds2", src=tmp_path / "empty")


def test_audio_without_a_modality_is_noted_and_out_inside_src_is_not_read_back(tmp_path):
    src = tmp_path / "mine"
    write_amass_stageii(src / "a.npz", BODY, 30.0, 45)
    write_audio(src / "a.wav", 1.6)
    (src / "notes.md").write_text("my data")
    out = src / "built"  # a dataset folder under the source is not scanned as input
    folder.build(out, src=src, progress=False)
    store = MotionStore.open(folder.build(out, src=src, progress=False, overwrite=True))
    assert len(store) == 1
    report = store.manifest["conversion"]
    assert report["audio_ignored_without_audio_modality"] == ["a"]
    assert report["other_files_ignored"] == ["notes.md"]
    assert not store[0].features
