"""Blender imports our BVH and glTF with the right bones, frames, fps and posed joints (skips without Blender)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from motioncraft.export.bvh import smplx_bvh_skeleton, write_bvh
from motioncraft.export.gltf import export_gltf
from motioncraft.skeleton import JOINT_NAMES, joint_positions

SCRIPT = Path(__file__).with_name("blender_import_bvh.py")
GLTF_SCRIPT = Path(__file__).with_name("blender_import_gltf.py")
BLENDER = shutil.which("blender")

pytestmark = pytest.mark.skipif(BLENDER is None, reason="Blender is not installed (optional: apt-get install blender)")


def _run_blender(bvh: Path, expected: dict, tmp_path: Path, script: Path = SCRIPT) -> subprocess.CompletedProcess:
    expected_path = tmp_path / "expected.json"
    expected_path.write_text(json.dumps(expected))
    cmd = [
        BLENDER,
        "-b",
        "--factory-startup",
        "--python-exit-code",
        "1",
        "--python",
        str(script),
        "--",
        str(bvh),
        str(expected_path),
    ]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False)


def test_blender_imports_our_bvh(tmp_path, make_motion):
    motion = make_motion(frames=20, fps=30.0, seed=5)
    bvh = write_bvh(motion, tmp_path / "m.bvh")
    frame = 7
    expected = {
        "joints": 55,
        "frames": motion.num_frames,
        "fps": motion.fps,
        "height": smplx_bvh_skeleton(motion.betas.double().mean(0)).rest_height(),
        "height_tolerance": 0.01,
        "posed": {
            "frame": frame,
            "names": list(JOINT_NAMES),
            "positions": joint_positions(motion.data.double())[frame].tolist(),
            "tolerance": 1e-3,
        },
    }
    result = _run_blender(bvh, expected, tmp_path)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert "MOTIONCRAFT_BLENDER_RESULT" in result.stdout


def test_blender_check_fails_on_a_wrong_expectation(tmp_path, make_motion):
    """The check script is not a tautology: a wrong frame count makes Blender exit non-zero."""
    motion = make_motion(frames=6, fps=30.0)
    bvh = write_bvh(motion, tmp_path / "m.bvh")
    expected = {"joints": 55, "frames": 7, "fps": 30.0, "height": smplx_bvh_skeleton().rest_height()}
    result = _run_blender(bvh, expected, tmp_path)
    assert result.returncode != 0
    assert "action frames 6 != 7" in result.stdout + result.stderr


def _skip_without_numpy(result: subprocess.CompletedProcess) -> None:
    if "No module named 'numpy'" in result.stdout + result.stderr:
        pytest.skip("Blender's glTF importer needs numpy in Blender's Python (apt-get install python3-numpy)")


@pytest.mark.parametrize("mannequin", [False, True], ids=["skeleton", "mannequin"])
def test_blender_imports_our_gltf(tmp_path, make_motion, mannequin):
    motion = make_motion(frames=20, fps=30.0, seed=5)
    glb = export_gltf(motion, tmp_path / "m.glb", mannequin=mannequin)
    frame = 7
    expected = {
        "joints": 55,
        "frames": motion.num_frames,
        "fps": motion.fps,
        "vertices": 24256 if mannequin else 0,
        "posed": {
            "frame": frame,
            "names": list(JOINT_NAMES),
            "positions": joint_positions(motion.data.double())[frame].tolist(),
            "tolerance": 1e-3,
        },
    }
    result = _run_blender(glb, expected, tmp_path, GLTF_SCRIPT)
    _skip_without_numpy(result)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert "MOTIONCRAFT_BLENDER_RESULT" in result.stdout


def test_blender_gltf_check_fails_on_a_wrong_expectation(tmp_path, make_motion):
    motion = make_motion(frames=6, fps=30.0)
    glb = export_gltf(motion, tmp_path / "m.glb")
    expected = {"joints": 55, "frames": 7, "fps": 30.0, "vertices": 0}
    result = _run_blender(glb, expected, tmp_path, GLTF_SCRIPT)
    _skip_without_numpy(result)
    assert result.returncode != 0
    assert "action frames 6 (6 keyed) != 7" in result.stdout + result.stderr
