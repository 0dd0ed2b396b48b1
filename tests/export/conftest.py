"""Fixtures for the export tests: small synthetic whole-body motions built in memory."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from motioncraft.motion import layout
from motioncraft.motion.motion import Motion

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"


def synthetic_motion(frames: int = 12, fps: float = 24.0, seed: int = 0, angle: float = 0.8) -> Motion:
    """Random rotations on every stored joint, a wandering root and a non-neutral body shape."""
    g = torch.Generator().manual_seed(seed)
    data = torch.zeros(frames, layout.FRAME_DIM)
    for name in layout.ROTATION_SLICES:
        width = layout.SLICES[name].stop - layout.SLICES[name].start
        data[:, layout.SLICES[name]] = angle * torch.randn(frames, width, generator=g)
    walk = torch.cumsum(0.05 * torch.randn(frames, 3, generator=g), 0)
    data[:, layout.SLICES["trans"]] = walk + torch.tensor([0.0, 1.0, 0.0])
    data[:, layout.SLICES["betas"]] = 0.7 * torch.randn(layout.NUM_BETAS, generator=g)
    data[:, layout.SLICES["face_expr"]] = 0.3 * torch.randn(frames, layout.NUM_EXPRESSION, generator=g)
    return Motion(data, fps, meta={"source": "test"})


@pytest.fixture
def make_motion():
    """The :func:`synthetic_motion` factory (tests cannot import conftest under importlib mode)."""
    return synthetic_motion


@pytest.fixture
def motion() -> Motion:
    return synthetic_motion()


@pytest.fixture
def shared_data() -> Path:
    """The team's real sample data folder; tests using it skip when it is absent."""
    if not DATA.is_dir():
        pytest.skip(f"shared sample data not found at {DATA.resolve()}")
    return DATA
