"""``motioncraft export``: every format, and bad input as a one-line error (exit 2) naming the file."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from motioncraft.cli.errors import run_guarded
from motioncraft.cli.export import main
from motioncraft.export import read_bvh
from motioncraft.motion import layout
from motioncraft.motion.motion import Motion


@pytest.fixture
def motion_file(tmp_path: Path) -> Path:
    g = torch.Generator().manual_seed(0)
    data = torch.zeros(8, layout.FRAME_DIM)
    data[:, :159] = 0.5 * torch.randn(8, 159, generator=g)
    data[:, layout.SLICES["trans"]] = torch.randn(8, 3, generator=g)
    return Motion(data, 30.0).save(tmp_path / "in.npz")


def _guarded(argv: list[str], capsys) -> tuple[int, str]:
    code = run_guarded(main, argv)
    err = capsys.readouterr().err.strip()
    return code, err


@pytest.mark.parametrize("fmt", ["mc", "amass", "beat2"])
def test_npz_formats_round_trip(tmp_path, motion_file, fmt, capsys):
    out = tmp_path / f"{fmt}.npz"
    assert main([str(motion_file), "--out", str(out), "--format", fmt]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    back, src = Motion.load(out), Motion.load(motion_file)
    if fmt != "mc":
        assert back.meta["source"] == fmt
    torch.testing.assert_close(back.pose_body, src.pose_body, atol=1e-6, rtol=0)
    torch.testing.assert_close(back.trans, src.trans, atol=1e-6, rtol=0)


def test_bvh_from_suffix_with_options(tmp_path, motion_file):
    out = tmp_path / "m.bvh"
    assert main([str(motion_file), "--out", str(out), "--unit", "cm", "--rotation-order", "XYZ", "--ground"]) == 0
    bvh = read_bvh(out)
    assert (bvh.num_frames, bvh.skeleton.num_joints, round(bvh.fps)) == (8, 55, 30)
    assert bvh.channels[1] == ("Xrotation", "Yrotation", "Zrotation")
    assert abs(bvh.skeleton.offsets[1]).max() > 5  # centimetres


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--format", "fbx"], "unknown export format 'fbx'; expected one of mc, amass, beat2, bvh"),
        (["--unit", "cm"], "bvh export only"),
        (["--rotation-order", "QQQ"], "ZXY"),
    ],
)
def test_bad_options(tmp_path, motion_file, args, match, capsys):
    out = tmp_path / ("o.bvh" if "--rotation-order" in args else "o.npz")
    code, err = _guarded([str(motion_file), "--out", str(out), *args], capsys)
    assert code == 2 and match in err and "\n" not in err
    assert not out.exists()


def test_bad_inputs_and_outputs_name_the_file(tmp_path, motion_file, capsys):
    missing = tmp_path / "nope.npz"
    code, err = _guarded([str(missing), "--out", str(tmp_path / "o.npz")], capsys)
    assert code == 2 and "nope.npz" in err and "does not exist" in err

    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(motion_file.read_bytes()[:200])
    code, err = _guarded([str(corrupt), "--out", str(tmp_path / "o.npz")], capsys)
    assert code == 2 and "corrupt.npz" in err

    existing = tmp_path / "exists.bvh"
    existing.write_text("keep")
    code, err = _guarded([str(motion_file), "--out", str(existing)], capsys)
    assert code == 2 and "exists.bvh" in err and "--overwrite" in err
    assert existing.read_text() == "keep"
    assert main([str(motion_file), "--out", str(existing), "--overwrite"]) == 0
    assert read_bvh(existing).num_frames == 8

    blocker = tmp_path / "blocker"
    blocker.write_text("")
    code, err = _guarded([str(motion_file), "--out", str(blocker / "o.npz")], capsys)
    assert code == 2 and "not a directory" in err

    code, err = _guarded([str(motion_file)], capsys)
    assert code == 2 and "--out" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["blocker", "corrupt.npz", "exists.bvh", "in.npz"]


def test_runs_as_a_module(tmp_path, motion_file):
    out = tmp_path / "m.bvh"
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    done = subprocess.run(
        [sys.executable, "-m", "motioncraft.cli.export", str(motion_file), "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert out.exists()
    other = str(tmp_path / "other.bvh")
    done = subprocess.run(
        [sys.executable, "-m", "motioncraft.cli.export", str(tmp_path / "x.npz"), "--out", other],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=120,
    )
    assert done.returncode == 2
    assert done.stderr.strip().startswith("motioncraft: error:") and "x.npz" in done.stderr


def test_works_through_the_dispatcher(tmp_path, motion_file):
    """The integrator registers ``export`` in ``motioncraft.cli.main.COMMANDS``; the module fits that table."""
    from motioncraft.cli.main import COMMANDS, dispatch

    commands = {**COMMANDS, "export": ("motioncraft.cli.export", "convert a motion file")}
    out = tmp_path / "d.npz"
    assert dispatch(["export", str(motion_file), "--out", str(out), "--format", "amass"], commands) == 0
    assert Motion.load(out).meta["source"] == "amass"


def test_glb_and_gltf_with_the_mannequin(tmp_path, motion_file, capsys):
    from motioncraft.export import read_gltf

    assert main([str(motion_file), "--out", str(tmp_path / "m.glb")]) == 0
    assert read_gltf(tmp_path / "m.glb").num_frames == 8 and read_gltf(tmp_path / "m.glb").num_vertices == 0
    assert main([str(motion_file), "--out", str(tmp_path / "m.gltf"), "--mannequin"]) == 0
    assert read_gltf(tmp_path / "m.gltf").num_vertices > 20000
    code, err = _guarded([str(motion_file), "--out", str(tmp_path / "m.bvh"), "--mannequin"], capsys)
    assert code == 2 and "--mannequin applies to glb/gltf export only" in err and not (tmp_path / "m.bvh").exists()
