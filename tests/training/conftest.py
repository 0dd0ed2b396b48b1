"""Tiny stage-1 models and datasets built in memory for the training tests."""

from __future__ import annotations

from pathlib import Path

import lightning as L
import numpy as np
import pytest
import torch

from motioncraft.data.store import DatasetWriter
from motioncraft.motion.layout import FRAME_DIM, SLICES

#: a backbone small enough to train in seconds on a CPU
TINY_BACKBONE = {
    "num_layers": 1,
    "part_dim": 16,
    "ff_dim": 32,
    "num_heads": 2,
    "moe_placement": "none",
    "max_frames": 64,
}
TINY_TEXT = {"text_width": 32, "text_layers": 1, "text_heads": 2, "text_ff_dim": 64}


def tiny_module(**overrides):
    from motioncraft.training import TextToMotionTraining

    kwargs = {"size": "tiny", "backbone": dict(TINY_BACKBONE), **TINY_TEXT, "cond_dropout": 0.0, "lr": 1e-3}
    kwargs.update(overrides)
    return TextToMotionTraining(**kwargs)


def clip_batch(num: int = 4, frames: int = 40, seed: int = 0) -> dict:
    """Distinct smooth clips with distinct captions, already in normalised units."""
    g = torch.Generator().manual_seed(seed)
    t = torch.linspace(0, 2 * torch.pi, frames)
    motion = torch.zeros(num, frames, FRAME_DIM)
    for i in range(num):
        phase = torch.rand(FRAME_DIM, generator=g) * 6.28
        motion[i] = torch.sin((i + 1) * t[:, None] + phase)
    present = torch.ones(num, FRAME_DIM, dtype=torch.bool)
    face = slice(SLICES["face_expr"].start, SLICES["face_shape"].stop)
    present[:, face] = False
    motion[:, :, face] = 0
    return {
        "motion": motion,
        "frame_mask": torch.ones(num, frames, dtype=torch.bool),
        "present": present,
        "caption": [f"a person performs move number {i}" for i in range(num)],
        "id": [f"clip{i}" for i in range(num)],
    }


def write_dataset(out: Path, num: int = 12, seed: int = 0) -> Path:
    """A small built dataset with train/val/test splits and real-shaped (unnormalised) values."""
    rng = np.random.default_rng(seed)
    present = np.ones(FRAME_DIM, dtype=bool)
    present[SLICES["face_expr"].start : SLICES["face_shape"].stop] = False
    with DatasetWriter(out, name="tiny", licence="CC0-1.0", sources=[]) as writer:
        for i in range(num):
            frames = int(rng.integers(48, 64))
            t = np.linspace(0, 2 * np.pi, frames)[:, None]
            motion = (0.3 * np.sin(t * (1 + i % 3) + np.arange(FRAME_DIM)[None] * 0.05)).astype(np.float32)
            motion[:, ~present] = 0
            split = "train" if i < num - 4 else ("val" if i < num - 2 else "test")
            writer.add(
                f"s{i:02d}", motion=motion, present=present, split=split, captions=[f"a person does move {i % 3}"]
            )
    return out


@pytest.fixture
def tiny_dataset(tmp_path: Path) -> Path:
    return write_dataset(tmp_path / "tiny-dataset")


def quick_trainer(root: Path, steps: int, callbacks: list[L.Callback]) -> L.Trainer:
    """A CPU trainer for ``steps`` steps with ``callbacks`` and nothing else: no logger, checkpoints, progress
    bar, model summary or validation."""
    return L.Trainer(
        max_steps=steps,
        accelerator="cpu",
        devices=1,
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        limit_val_batches=0,
        num_sanity_val_steps=0,
        callbacks=callbacks,
        default_root_dir=str(root),
    )
