"""Fixtures for the render tests: tiny synthetic motions and audio built in memory."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from motioncraft.motion import layout
from motioncraft.motion.motion import Motion
from motioncraft.skeleton import JOINT_INDEX

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"


def walking_motion(frames: int = 20, fps: float = 30.0, seed: int = 0) -> Motion:
    """A body that swings its arms and legs while walking forward (+Z) and standing on the floor."""
    g = torch.Generator().manual_seed(seed)
    t = torch.arange(frames) / fps
    data = torch.zeros(frames, layout.FRAME_DIM)
    swing = 0.5 * torch.sin(2 * math.pi * 1.2 * t)
    for joint, sign in (("left_hip", 1), ("right_hip", -1), ("left_shoulder", -1), ("right_shoulder", 1)):
        data[:, layout.joint_dims(JOINT_INDEX[joint]).start] = sign * swing
    data[:, layout.SLICES["pose_hand"]] = 0.2 * torch.randn(90, generator=g)
    data[:, layout.SLICES["trans"]] = torch.stack([torch.zeros(frames), torch.full((frames,), 1.0), 1.2 * t], 1)
    return Motion(data, fps)


@pytest.fixture
def make_motion():
    """The :func:`walking_motion` factory (tests cannot import conftest under importlib mode)."""
    return walking_motion


@pytest.fixture
def motion() -> Motion:
    return walking_motion()


@pytest.fixture
def tone() -> tuple[np.ndarray, int]:
    """Two seconds of a 440 Hz tone at 16 kHz."""
    rate = 16000
    t = np.arange(2 * rate) / rate
    return (0.3 * np.sin(2 * np.pi * 440 * t)).astype(np.float32), rate


@pytest.fixture
def shared_data() -> Path:
    if not DATA.is_dir():
        pytest.skip(f"shared sample data not found at {DATA.resolve()}")
    return DATA
