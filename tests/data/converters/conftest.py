"""Tiny source copies in the native formats of HumanML3D/AMASS, BEAT2 and FineDance, written in tmp_path."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

SHARED_DATA = Path(__file__).resolve().parents[3] / ".." / "shared" / "data"


def write_amass_npz(path: Path, *, fps: float, frames: int, seed: int = 0, fps_key: str = "mocap_frame_rate") -> Path:
    """An AMASS SMPL-X stageii-like npz: a person standing upright in AMASS's Z-up world, moving a little."""
    rng = np.random.default_rng(seed)
    poses = rng.normal(scale=0.15, size=(frames, 165))
    poses[:, 0:3] = [math.pi / 2, 0.0, 0.0]  # SMPL-X's +Y up turned onto the world's +Z
    poses[:, 3:66] += np.linspace(0, 0.3, frames)[:, None]  # a slow drift so frames are distinguishable
    trans = np.zeros((frames, 3))
    trans[:, 0] = np.linspace(0.0, 1.0, frames)
    trans[:, 2] = 0.95
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(
        path,
        poses=poses,
        trans=trans,
        betas=rng.normal(scale=0.5, size=16),
        gender=np.array("neutral"),
        surface_model_type=np.array("smplx"),
        **{fps_key: np.array(float(fps))},
    )
    return path


def write_wav(path: Path, seconds: float, *, sr: int = 16000, seed: int = 0, bpm: float = 120.0) -> Path:
    """A non-silent test signal: noise bursts on a beat grid over a quiet tone."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(seconds * sr))) / sr
    y = 0.05 * np.sin(2 * np.pi * 220.0 * t)
    period = 60.0 / bpm
    burst = (t % period) < 0.06
    y = y + burst * rng.normal(scale=0.3, size=t.shape)
    path.parent.mkdir(parents=True, exist_ok=True)
    sf.write(str(path), y.astype(np.float32), sr, subtype="PCM_16")
    return path


@pytest.fixture
def amass_npz():
    return write_amass_npz


@pytest.fixture
def wav():
    return write_wav


@pytest.fixture
def shared_data() -> Path:
    return SHARED_DATA
