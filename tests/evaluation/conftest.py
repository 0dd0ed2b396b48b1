"""Fixtures for the evaluator tests: a fast fake text backend, tiny evaluators, clips and built datasets."""

from __future__ import annotations

import zlib
from pathlib import Path

import numpy as np
import pytest
import torch
from torch import nn

from motioncraft.data.store import DatasetWriter
from motioncraft.motion.layout import FRAME_DIM, SLICES
from motioncraft.text.backends import check_captions

#: an evaluator small enough to train for a few steps in about a second
TINY = {"latent_dim": 16, "ff_dim": 32, "num_layers": 1, "num_heads": 2, "dropout": 0.0}


class FakeBackend(nn.Module):
    """Deterministic stand-in for a frozen text backend: one token per word (+1), seeded by the word."""

    name = "fake"

    def __init__(self, dim: int = 12):
        super().__init__()
        self.dim, self.max_length = dim, 64
        # like a real backend, nothing of it enters the evaluator's state dict
        self.register_buffer("anchor", torch.zeros(1), persistent=False)

    @property
    def identity(self) -> str:
        return f"fake-{self.dim}"

    @property
    def device(self) -> torch.device:
        return self.anchor.device

    def spec(self) -> dict:
        return {"name": self.name, "dim": self.dim}

    def forward(self, captions):
        captions = check_captions(captions)
        rows = [self._row(c) for c in captions]
        length = max(r.shape[0] for r in rows)
        states = torch.zeros(len(captions), length, self.dim)
        mask = torch.zeros(len(captions), length, dtype=torch.bool)
        for i, r in enumerate(rows):
            states[i, : len(r)], mask[i, : len(r)] = r, True
        return states, mask

    def _row(self, caption: str) -> torch.Tensor:
        words = ["<s>", *caption.split()]
        return torch.stack(
            [torch.randn(self.dim, generator=torch.Generator().manual_seed(zlib.crc32(w.encode()))) for w in words]
        )


@pytest.fixture(autouse=True)
def _one_thread():
    """Tiny tensors: one intra-op thread is faster than two fighting over a loaded machine."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture
def fake_text(monkeypatch: pytest.MonkeyPatch):
    """Make every text backend the evaluator builds a :class:`FakeBackend` (also when loading a folder)."""
    import motioncraft.evaluation.evaluator as evaluator_module

    monkeypatch.setattr(evaluator_module, "build_text_backend", lambda name, **kw: FakeBackend(**kw))
    return FakeBackend


def tiny_evaluator(**overrides):
    from motioncraft.evaluation.evaluator import TextMotionEvaluator

    return TextMotionEvaluator(FakeBackend(), **{**TINY, **overrides})


CAPTIONS = ["a person walks forward", "someone jumps twice", "a man waves his hand", "a dancer spins around"]


def clip_batch(num: int = 4, frames: int = 24, seed: int = 0) -> dict:
    """Distinct smooth clips with distinct captions, in normalised units; the face is absent."""
    g = torch.Generator().manual_seed(seed)
    t = torch.linspace(0, 2 * torch.pi, frames)
    motion = torch.stack(
        [torch.sin((i + 1) * t[:, None] + torch.rand(FRAME_DIM, generator=g) * 6.28) for i in range(num)]
    )
    present = torch.ones(num, FRAME_DIM, dtype=torch.bool)
    face = slice(SLICES["face_expr"].start, SLICES["face_shape"].stop)
    present[:, face] = False
    motion[:, :, face] = 0
    frame_mask = torch.ones(num, frames, dtype=torch.bool)
    frame_mask[-1, frames - 5 :] = False
    motion[-1, frames - 5 :] = 0
    return {
        "motion": motion,
        "frame_mask": frame_mask,
        "present": present,
        "caption": [CAPTIONS[i % len(CAPTIONS)] + ("" if i < len(CAPTIONS) else f" {i}") for i in range(num)],
        "id": [f"clip{i}" for i in range(num)],
    }


def write_dataset(out: Path, *, train: int = 8, val: int = 4, name: str = "tiny-eval", seed: int = 0) -> Path:
    """A small built dataset (unnormalised values, no face) with ``train``/``val`` sequences and 2 test ones."""
    rng = np.random.default_rng(seed)
    present = np.ones(FRAME_DIM, dtype=bool)
    present[SLICES["face_expr"].start : SLICES["face_shape"].stop] = False
    with DatasetWriter(out, name=name, licence="CC0-1.0", sources=[]) as writer:
        for i in range(train + val + 2):
            frames = int(rng.integers(40, 48))
            t = np.linspace(0, 2 * np.pi, frames)[:, None]
            motion = (0.3 * np.sin(t * (1 + i % 4) + np.arange(FRAME_DIM)[None] * 0.05 * (1 + i % 3))).astype(
                np.float32
            )
            motion[:, ~present] = 0
            split = "train" if i < train else ("val" if i < train + val else "test")
            writer.add(
                f"s{i:03d}", motion=motion, present=present, split=split, captions=[f"{CAPTIONS[i % 4]} {i % 7}"]
            )
    return out
