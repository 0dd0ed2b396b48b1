"""Tiny in-memory datasets for the store, windows, DataModule and CLI tests."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from motioncraft.data.store import DatasetWriter

SPLIT_CYCLE = ("train", "train", "val", "test")


def make_sequence(
    i: int,
    num_frames: int,
    *,
    rng: np.random.Generator,
    face: bool = True,
    speech_rate: float | None = 30.0,
    audio: bool = False,
    split: str | None = None,
) -> dict[str, Any]:
    """One sequence for ``DatasetWriter.add``: column 0 holds the frame index so crops are traceable."""
    motion = rng.normal(size=(num_frames, 322)).astype(np.float32)
    motion[:, 0] = np.arange(num_frames, dtype=np.float32)
    present = np.ones(322, dtype=bool)
    if not face:
        present[159:309] = False
    seq: dict[str, Any] = {
        "seq_id": f"seq{i:03d}",
        "motion": motion,
        "present": present,
        "split": split or SPLIT_CYCLE[i % len(SPLIT_CYCLE)],
        "captions": [f"a person does action {i}", f"someone performs move {i}", f"action number {i}"],
        "meta": {"n": i},
    }
    if speech_rate is not None:
        t = round(num_frames * speech_rate / 30.0)
        feats = rng.normal(size=(t, 2)).astype(np.float32)
        feats[:, 0] = np.arange(t, dtype=np.float32) * 30.0 / speech_rate  # the motion frame of each feature frame
        seq["features"] = {"speech": feats}
    if audio:
        seq["audio"] = (rng.uniform(-0.5, 0.5, 800).astype(np.float32), 8000)
    return seq


def make_sequences(n: int, *, seed: int = 0, lengths: Sequence[int] | None = None, **kw: Any) -> list[dict[str, Any]]:
    rng = np.random.default_rng(seed)
    lengths = lengths or [int(x) for x in rng.integers(50, 260, size=n)]
    return [make_sequence(i, lengths[i], rng=rng, face=i % 2 == 0, **kw) for i in range(n)]


def write_dataset(
    out: Path, seqs: Sequence[dict[str, Any]], *, name: str = "tiny", rate: float = 30.0, overwrite: bool = False
) -> Path:
    with DatasetWriter(
        out,
        name=name,
        licence="CC0-1.0",
        sources=[],
        overwrite=overwrite,
        params={"n": len(seqs)},
        modalities={"speech": rate},
    ) as w:
        for s in seqs:
            if not w.has(s["seq_id"]):
                w.add(**s)
    return out


@pytest.fixture
def tiny_dataset(tmp_path: Path) -> Callable[..., Path]:
    """Factory: ``tiny_dataset(name="a", n=8, **make_sequences kwargs) -> dataset folder``."""

    def build(name: str = "tiny", n: int = 8, seed: int = 0, rate: float = 30.0, **kw: Any) -> Path:
        return write_dataset(
            tmp_path / name, make_sequences(n, seed=seed, speech_rate=rate, **kw), name=name, rate=rate
        )

    return build


@pytest.fixture
def seq_factory() -> Callable[..., list[dict[str, Any]]]:
    """Factory: ``seq_factory(n, seed=0, lengths=None, speech_rate=30.0, audio=False)`` → kwargs for ``add``."""
    return make_sequences


@pytest.fixture
def write_dataset_dir() -> Callable[..., Path]:
    """``write_dataset_dir(out_dir, sequences, name=..., rate=..., overwrite=...)`` → built dataset folder."""
    return write_dataset
