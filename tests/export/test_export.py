"""export_motion: the npz conventions round-trip through the loaders; format inference; output checks."""

from __future__ import annotations

import pytest
import torch

from motioncraft.errors import ConfigError, OutputExistsError
from motioncraft.export import EXPORT_FORMATS, export_format_for, export_motion, read_bvh
from motioncraft.motion.motion import Motion

BODY = ("root_orient", "pose_body", "pose_hand", "pose_jaw", "trans", "betas")


def _assert_slots_equal(a: Motion, b: Motion, slots=BODY, atol=1e-6) -> None:
    for slot in slots:
        torch.testing.assert_close(a.slot(slot), b.slot(slot), atol=atol, rtol=0, msg=f"slot {slot}")


def test_mc_is_lossless(tmp_path, motion):
    back = Motion.load(export_motion(motion, tmp_path / "m.npz", "mc"))
    torch.testing.assert_close(back.data, motion.data, atol=0, rtol=0)
    assert back.fps == motion.fps
    assert torch.equal(back.present, motion.present)


@pytest.mark.parametrize("convention", ["amass", "beat2"])
def test_smplx_conventions_round_trip_the_body(tmp_path, motion, convention):
    path = export_motion(motion, tmp_path / f"{convention}.npz", convention)
    back = Motion.load(path)
    assert back.meta["source"] == convention
    assert back.fps == motion.fps
    _assert_slots_equal(back, motion)
    if convention == "beat2":
        _assert_slots_equal(back, motion, ("face_expr",))
    else:
        assert not back.is_present("face_expr")


def test_real_beat2_file_exports_to_amass_and_bvh(tmp_path, shared_data):
    src = shared_data / "beat2" / "smplxflame_30" / "2_scott_0_1_1.npz"
    if not src.exists():
        pytest.skip(f"BEAT2 sample {src} not found")
    motion = Motion.load(src).crop(0, 60)
    amass = Motion.load(export_motion(motion, tmp_path / "a.npz", "amass"))
    _assert_slots_equal(amass, motion)
    bvh = read_bvh(export_motion(motion, tmp_path / "a.bvh"))
    assert (bvh.num_frames, bvh.skeleton.num_joints) == (60, 55)
    assert bvh.fps == pytest.approx(30.0)


def test_format_from_suffix_and_unknown_formats(tmp_path):
    assert export_format_for(tmp_path / "x.bvh") == "bvh"
    assert export_format_for(tmp_path / "x.NPZ") == "amass"  # DEFAULT_CONVENTION, as Motion.save and generate
    assert export_format_for(tmp_path / "x.npz", "beat2") == "beat2"
    with pytest.raises(ConfigError, match="mc, amass, beat2, bvh, glb, gltf"):
        export_format_for(tmp_path / "x.npz", "fbx")
    with pytest.raises(ConfigError, match="suffix"):
        export_format_for(tmp_path / "x.fbx")
    assert export_format_for(tmp_path / "x.GLB") == "glb"
    assert export_format_for(tmp_path / "x.gltf") == "gltf"
    assert set(EXPORT_FORMATS) == {"mc", "amass", "beat2", "bvh", "glb", "gltf"}


def test_bvh_options_only_for_bvh(tmp_path, motion):
    with pytest.raises(ConfigError, match=r"unit do not apply to 'amass' export \(accepted: none\)"):
        export_motion(motion, tmp_path / "x.npz", "amass", unit="cm")
    with pytest.raises(ConfigError, match=r"unit do not apply to 'glb' export \(accepted: mannequin\)"):
        export_motion(motion, tmp_path / "x.glb", unit="cm")
    path = export_motion(motion, tmp_path / "x.bvh", unit="cm", rotation_order="XYZ")
    assert read_bvh(path).channels[1] == ("Xrotation", "Yrotation", "Zrotation")


def test_output_checks(tmp_path, motion):
    existing = tmp_path / "e.npz"
    existing.write_bytes(b"old")
    with pytest.raises(OutputExistsError, match="e.npz"):
        export_motion(motion, existing, "mc")
    assert existing.read_bytes() == b"old"
    export_motion(motion, existing, "mc", overwrite=True)
    assert Motion.load(existing).num_frames == motion.num_frames
