"""Blender imports our BVH with the right bone count, frames, fps, height and posed joints (skips without Blender)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from motioncraft.export.bvh import smplx_bvh_skeleton, write_bvh
from motioncraft.skeleton import JOINT_NAMES, joint_positions

SCRIPT = Path(__file__).with_name("blender_import_bvh.py")
BLENDER = shutil.which("blender")

pytestmark = pytest.mark.skipif(BLENDER is None, reason="Blender is not installed (optional: apt-get install blender)")


def _run_blender(bvh: Path, expected: dict, tmp_path: Path) -> subprocess.CompletedProcess:
    expected_path = tmp_path / "expected.json"
    expected_path.write_text(json.dumps(expected))
    cmd = [
        BLENDER,
        "-b",
        "--factory-startup",
        "--python-exit-code",
        "1",
        "--python",
        str(SCRIPT),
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
