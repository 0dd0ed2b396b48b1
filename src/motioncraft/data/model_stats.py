"""Normalisation statistics of the values a model sees, when its representation changes some of them.

A dataset's ``stats.npz`` describes the raw 322 values. A model with a canonical frame or a root velocity
(:mod:`motioncraft.motion.representation`) models other values in the root-orientation and translation
slots; their statistics are measured here on the training windows the model will see — the sequences
cut into windows of the model's length, each expressed in its own frame — and every other value keeps the
dataset's statistics exactly.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from motioncraft.data.stats import STD_FLOOR, Stats, StatsAccumulator

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.data.store import MotionStore
    from motioncraft.motion.representation import MotionRepresentation

#: std floor of a ground-plane root step (m/frame): 1 mm a frame, 3 cm/s, well under a walking step (1-3 cm).
STEP_STD_FLOOR = 1e-3


def representation_stats(
    stores: Sequence[MotionStore],
    representation: MotionRepresentation,
    base: Stats,
    *,
    split: str = "train",
    window: int = 196,
    zero_mean_steps: bool = False,
) -> Stats:
    """``base`` (the raw statistics of ``stores``) with the changed values measured under ``representation``.

    Each sequence of ``split`` (all splits when none is in ``split``) is cut into windows of ``window`` frames
    every ``window // 2`` (one window for shorter sequences), encoded, and accumulated over its present values.
    ``zero_mean_steps`` centres the ground-plane root steps of ``root="velocity"`` on 0 instead of their mean
    (their scale is then the root mean square): a normalised 0 is standing still, not the data's average
    drift, so where the denoiser is unsure the body stays where it is.
    """
    import torch

    from motioncraft.motion.representation import CHANGED_DIMS, STEP_DIMS

    if representation.is_identity:
        return base
    changed = np.asarray(CHANGED_DIMS)
    acc = StatsAccumulator(len(changed))
    stride = max(1, window // 2)
    for store in stores:
        sequences = store.split(split) or list(store)
        for seq in sequences:
            present = np.asarray(store.present(seq))[changed]
            motion = np.asarray(store.motion(seq), dtype=np.float64)
            starts = range(0, max(1, len(motion) - window + 1), stride)
            windows = (
                torch.stack([torch.from_numpy(motion[s : s + window]) for s in starts])
                if len(motion) >= window
                else torch.from_numpy(motion)[None]
            )
            values, _ = representation.encode(windows)
            acc.update(values[..., changed].reshape(-1, len(changed)).numpy(), present)
    measured = acc.result(std_floor=base.std_floor)
    mean, std, var, count = base.mean.copy(), base.std.copy(), base.var.copy(), base.count.copy()
    mean[changed], var[changed], count[changed] = measured.mean, measured.var, measured.count
    floors = np.where(np.isin(changed, STEP_DIMS), STEP_STD_FLOOR, base.std_floor or STD_FLOOR)
    seen = measured.count > 0
    spread = measured.var
    if zero_mean_steps and representation.root == "velocity":
        steps = np.isin(changed, STEP_DIMS)
        spread = np.where(steps, measured.var + measured.mean**2, measured.var)
        mean[changed] = np.where(steps, 0.0, measured.mean)
    std[changed] = np.where(seen, np.maximum(np.sqrt(spread), floors), 1.0).astype(np.float32)
    return Stats(
        mean=mean, std=std, var=var, count=count, num_frames=base.num_frames, split=base.split, std_floor=base.std_floor
    )


def with_height_std(stats: Stats, height_std: float) -> Stats:
    """``stats`` with the root height's std replaced by ``height_std`` (metres), every other value unchanged.

    A dataset's measured height spread is mostly how heights differ between clips (bodies, sitting, lying), not
    how one clip's height moves (``TextToMotionTraining(root_height_std=...)``).
    """
    from motioncraft.motion.representation import HEIGHT_DIM

    std = stats.std.copy()
    std[HEIGHT_DIM] = np.float32(height_std)
    return dataclasses.replace(stats, std=std)
