"""Normalisation statistics of a dataset and the normaliser that applies them.

Statistics are computed over the TRAIN split (all splits when a dataset has no train split), per frame
value, using only the sequences where that value is real data (``present``). Conventions:

* ``std`` is floored at :data:`STD_FLOOR` (0.01, in the value's own unit: radians, metres, coefficients),
  so near-constant values (betas of a single subject, an unused expression coefficient) do not blow up
  under normalisation; the unfloored population variance is kept in ``var`` so statistics of several
  datasets can be combined exactly (:meth:`Stats.combine`).
* A value that is never present gets mean 0 and std 1 (``count`` 0).
* Every absent value has the neutral value 0 in raw space (rest pose, neutral face, mean shape) and 0 in
  normalised space: :class:`Normalizer` maps masked dims to these instead of applying the statistics.
"""

from __future__ import annotations

import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

import numpy as np

from motioncraft.errors import InputFileError
from motioncraft.io.atomic import atomic_path
from motioncraft.motion.layout import NEUTRAL_VALUE

if TYPE_CHECKING:
    import torch

STD_FLOOR = 1e-2

_KEYS = ("mean", "std", "var", "count")


@dataclass(frozen=True)
class Stats:
    """Per-value statistics ``(D,)``; ``num_frames`` frames of split ``split`` went into them."""

    mean: np.ndarray
    std: np.ndarray
    var: np.ndarray
    count: np.ndarray
    num_frames: int
    split: str = "train"
    std_floor: float = STD_FLOOR

    @property
    def dim(self) -> int:
        return int(self.mean.shape[0])

    def save(self, path: str | Path, *, overwrite: bool = True) -> Path:
        """Write ``stats.npz`` (plain arrays only; loads without pickle)."""
        with atomic_path(path, overwrite=overwrite) as tmp:
            np.savez(
                tmp,
                mean=self.mean.astype(np.float32),
                std=self.std.astype(np.float32),
                var=self.var.astype(np.float64),
                count=self.count.astype(np.int64),
                num_frames=np.int64(self.num_frames),
                split=np.str_(self.split),
                std_floor=np.float64(self.std_floor),
            )
        return Path(path)

    @classmethod
    def load(cls, path: str | Path, *, dim: int | None = None) -> Stats:
        """Read and validate a ``stats.npz``; any problem raises :class:`InputFileError` naming the file."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                missing = [k for k in (*_KEYS, "num_frames") if k not in z.files]
                if missing:
                    raise InputFileError(f"statistics file lacks {', '.join(missing)}", path=path)
                arrays = {k: np.asarray(z[k]) for k in _KEYS}
                num_frames = int(z["num_frames"])
                split = str(z["split"]) if "split" in z.files else "train"
                floor = float(z["std_floor"]) if "std_floor" in z.files else STD_FLOOR
        except InputFileError:
            raise
        except FileNotFoundError:
            raise InputFileError("statistics file is missing", path=path) from None
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, NotImplementedError) as exc:
            raise InputFileError(f"cannot read statistics ({exc})", path=path) from None
        shapes = {k: a.shape for k, a in arrays.items()}
        expected = (dim,) if dim is not None else arrays["mean"].shape
        if len(expected) != 1 or any(s != expected for s in shapes.values()):
            raise InputFileError(f"statistics have shapes {shapes}, expected all {expected}", path=path)
        if not all(np.isfinite(arrays[k]).all() for k in ("mean", "std", "var")):
            raise InputFileError("statistics contain NaN or infinite values", path=path)
        if (arrays["std"] <= 0).any():
            raise InputFileError("statistics contain a non-positive std", path=path)
        return cls(
            mean=arrays["mean"].astype(np.float32),
            std=arrays["std"].astype(np.float32),
            var=arrays["var"].astype(np.float64),
            count=arrays["count"].astype(np.int64),
            num_frames=num_frames,
            split=split,
            std_floor=floor,
        )

    @classmethod
    def combine(cls, parts: Sequence[Stats]) -> Stats:
        """Exact statistics of the union of the frames behind ``parts`` (e.g. several datasets)."""
        if not parts:
            raise ValueError("Stats.combine needs at least one Stats")
        acc = StatsAccumulator(parts[0].dim)
        for s in parts:
            acc.merge(s.count, s.mean.astype(np.float64), s.var * s.count, s.num_frames)
        return acc.result(split="+".join(sorted({s.split for s in parts})), std_floor=parts[0].std_floor)


class StatsAccumulator:
    """Streaming per-value mean/variance over masked frames (Chan et al.'s parallel update, float64)."""

    def __init__(self, dim: int):
        self.count = np.zeros(dim, dtype=np.int64)
        self.mean = np.zeros(dim, dtype=np.float64)
        self.m2 = np.zeros(dim, dtype=np.float64)
        self.num_frames = 0

    def update(self, motion: np.ndarray, present: np.ndarray) -> None:
        """Add the frames ``motion (F, D)`` of one sequence whose present values are ``present (D,)``."""
        x = np.asarray(motion, dtype=np.float64)[:, present]
        n = x.shape[0]
        if n == 0:
            return
        mean_b = x.mean(axis=0)
        m2_b = np.square(x - mean_b).sum(axis=0)
        count_b = np.zeros_like(self.count)
        count_b[present] = n
        full_mean = np.zeros_like(self.mean)
        full_mean[present] = mean_b
        full_m2 = np.zeros_like(self.m2)
        full_m2[present] = m2_b
        self.merge(count_b, full_mean, full_m2, n)

    def merge(self, count_b: np.ndarray, mean_b: np.ndarray, m2_b: np.ndarray, num_frames: int) -> None:
        n_a = self.count.astype(np.float64)
        n_b = count_b.astype(np.float64)
        n = n_a + n_b
        safe = np.where(n > 0, n, 1.0)
        delta = mean_b - self.mean
        self.mean = self.mean + delta * n_b / safe
        self.m2 = self.m2 + m2_b + np.square(delta) * n_a * n_b / safe
        self.count = self.count + count_b
        self.num_frames += int(num_frames)

    def result(self, *, split: str = "train", std_floor: float = STD_FLOOR) -> Stats:
        seen = self.count > 0
        var = np.where(seen, self.m2 / np.maximum(self.count, 1), 0.0)
        std = np.where(seen, np.maximum(np.sqrt(var), std_floor), 1.0)
        mean = np.where(seen, self.mean, 0.0)
        return Stats(
            mean=mean.astype(np.float32),
            std=std.astype(np.float32),
            var=var,
            count=self.count.copy(),
            num_frames=self.num_frames,
            split=split,
            std_floor=std_floor,
        )


ArrayT = TypeVar("ArrayT", np.ndarray, "torch.Tensor")


class Normalizer:
    """``(x - mean) / std`` and back, for numpy arrays and torch tensors of shape ``(..., D)``.

    ``present`` (``(D,)``, or ``(B, D)`` for a batch ``(B, F, D)``) marks real values; masked values are set
    to 0 when normalising and to the neutral raw value when denormalising.
    """

    def __init__(self, mean: np.ndarray, std: np.ndarray, *, neutral: float = NEUTRAL_VALUE):
        self.mean = np.asarray(mean, dtype=np.float32)
        self.std = np.asarray(std, dtype=np.float32)
        if self.mean.shape != self.std.shape or self.mean.ndim != 1:
            raise ValueError(f"mean and std must be equal 1-D shapes, got {self.mean.shape} and {self.std.shape}")
        if not (self.std > 0).all():
            raise ValueError("std must be positive everywhere")
        self.neutral = float(neutral)

    @classmethod
    def from_stats(cls, stats: Stats) -> Normalizer:
        return cls(stats.mean, stats.std)

    @property
    def dim(self) -> int:
        return int(self.mean.shape[0])

    def normalize(self, x: ArrayT, present: ArrayT | None = None) -> ArrayT:
        mean, std = self._like(self.mean, x), self._like(self.std, x)
        return self._masked((x - mean) / std, present, 0.0)

    def denormalize(self, z: ArrayT, present: ArrayT | None = None) -> ArrayT:
        mean, std = self._like(self.mean, z), self._like(self.std, z)
        return self._masked(z * std + mean, present, self.neutral)

    @staticmethod
    def _like(values: np.ndarray, x: ArrayT) -> ArrayT:
        if isinstance(x, np.ndarray):
            return values.astype(x.dtype if x.dtype.kind == "f" else np.float32, copy=False)
        import torch

        if isinstance(x, torch.Tensor):
            return torch.as_tensor(values, dtype=x.dtype if x.is_floating_point() else torch.float32, device=x.device)
        raise TypeError(f"expected a numpy array or torch tensor, got {type(x).__name__}")

    @staticmethod
    def _masked(x: ArrayT, present: ArrayT | None, fill: float) -> ArrayT:
        if present is None:
            return x
        if isinstance(x, np.ndarray):
            mask = np.asarray(present, dtype=bool)
            if mask.ndim >= 1 and mask.ndim == x.ndim - 1:
                mask = np.expand_dims(mask, -2)
            return np.where(mask, x, np.asarray(fill, dtype=x.dtype))
        import torch

        mask = torch.as_tensor(present, dtype=torch.bool, device=x.device)
        if mask.ndim >= 1 and mask.ndim == x.ndim - 1:
            mask = mask.unsqueeze(-2)
        fill_t = torch.full((), fill, dtype=x.dtype, device=x.device)
        return torch.where(mask, x, fill_t)
