"""The Lightning DataModule every recipe uses: a built dataset (or several) → windowed, normalised batches."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import lightning as L
import torch
from torch.utils.data import ConcatDataset, DataLoader, Dataset

from motioncraft.data.stats import Normalizer, Stats
from motioncraft.data.store import SPLITS, MotionStore
from motioncraft.data.windows import FixedWindows, TextMotionWindows, collate
from motioncraft.errors import ConfigError

Task = Literal["t2m", "s2g", "m2d"]

#: Per task: the condition modality it needs and its default (window, stride) (DESIGN.md §6).
TASK_DEFAULTS: dict[str, tuple[str | None, int, int]] = {
    "t2m": (None, 64, 64),
    "s2g": ("speech", 64, 64),
    "m2d": ("music", 120, 30),
}


class MotionDataModule(L.LightningDataModule):
    """Batches from one or several built datasets (``data_dir``; several are concatenated, as in the paper's Mix).

    ``t2m`` crops ``[min_frames, max_frames]`` frames per sequence; ``s2g``/``m2d`` cut fixed windows
    (``window``/``stride``, default 64/64 for speech and 120/30 for music) with the features of ``modality``
    (default speech / music). Batches are dicts, see :func:`motioncraft.data.windows.collate`. With several
    datasets the statistics of their union are used (exact; :meth:`Stats.combine`).
    """

    def __init__(
        self,
        data_dir: str | list[str],
        task: Task = "t2m",
        batch_size: int = 32,
        num_workers: int = 0,
        min_frames: int = 40,
        max_frames: int = 196,
        window: int | None = None,
        stride: int | None = None,
        modality: str | None = None,
        seed: int = 0,
        persistent_workers: bool | None = None,
        pin_memory: bool = False,
        drop_last: bool = False,
    ):
        super().__init__()
        if task not in TASK_DEFAULTS:
            raise ConfigError(f"unknown task {task!r}; expected one of {', '.join(TASK_DEFAULTS)}")
        if batch_size < 1 or num_workers < 0:
            raise ConfigError(f"need batch_size >= 1 and num_workers >= 0, got {batch_size} and {num_workers}")
        dirs = [data_dir] if isinstance(data_dir, str | Path) else list(data_dir)
        if not dirs:
            raise ConfigError("data_dir must name at least one dataset folder")
        default_modality, default_window, default_stride = TASK_DEFAULTS[task]
        self.data_dirs = [Path(d) for d in dirs]
        self.task = task
        self.batch_size = batch_size
        self.num_workers = num_workers
        self.min_frames = min_frames
        self.max_frames = max_frames
        self.window = default_window if window is None else window
        self.stride = default_stride if stride is None else stride
        self.modality = modality or default_modality
        self.seed = seed
        self.persistent_workers = (
            num_workers > 0 if persistent_workers is None else persistent_workers and num_workers > 0
        )
        self.pin_memory = pin_memory
        self.drop_last = drop_last
        self.stores: list[MotionStore] = []
        self.stats: Stats | None = None
        self.normalizer: Normalizer | None = None
        self._datasets: dict[str, Dataset] = {}

    def setup(self, stage: str | None = None) -> None:
        if self.stores:
            return
        stores = [MotionStore.open(d) for d in self.data_dirs]
        if self.modality is not None:
            for s in stores:
                if self.modality not in s.modalities:
                    have = ", ".join(s.modalities) or "none"
                    raise ConfigError(
                        f"task {self.task!r} needs {self.modality!r} features but dataset {s.name!r} has {have}",
                        path=s.path,
                    )
            rates = {(s.modalities[self.modality].rate, s.modalities[self.modality].feature_dim) for s in stores}
            if len(rates) > 1:
                raise ConfigError(
                    f"the datasets store {self.modality!r} features at different rates/dims: {sorted(rates)}"
                )
        self.stats = stores[0].stats if len(stores) == 1 else Stats.combine([s.stats for s in stores])
        self.normalizer = Normalizer.from_stats(self.stats)
        self.stores = stores
        self._datasets = {split: self._make(split) for split in SPLITS}

    def _make(self, split: str) -> Dataset:
        parts: list[Dataset] = []
        for store in self.stores:
            if self.modality is None:
                ds: Dataset = TextMotionWindows(
                    store, split, self.min_frames, self.max_frames, normalizer=self.normalizer
                )
            else:
                ds = FixedWindows(store, split, self.modality, self.window, self.stride, normalizer=self.normalizer)
            parts.append(ds)
        return parts[0] if len(parts) == 1 else ConcatDataset(parts)

    # -- introspection for models and recipes ------------------------------------------
    @property
    def feature_dims(self) -> dict[str, int]:
        """Condition feature widths per modality (after ``setup``)."""
        self._require_setup()
        return {m: info.feature_dim for m, info in self.stores[0].modalities.items()}

    def dataset(self, split: str) -> Dataset:
        self._require_setup()
        return self._datasets[split]

    def _require_setup(self) -> None:
        if not self.stores:
            raise RuntimeError("call MotionDataModule.setup() first")

    # -- loaders ------------------------------------------------------------------------
    def _loader(self, split: str, *, shuffle: bool) -> DataLoader:
        self._require_setup()
        ds = self._datasets[split]
        if split == "train" and len(ds) == 0:
            names = ", ".join(str(d) for d in self.data_dirs)
            raise ConfigError(f"no {self.task} training items in {names} (all sequences too short or lacking features)")
        kwargs: dict[str, Any] = {}
        if self.num_workers > 0:
            kwargs["persistent_workers"] = self.persistent_workers
        return DataLoader(
            ds,
            batch_size=self.batch_size,
            shuffle=shuffle,
            num_workers=self.num_workers,
            collate_fn=collate,
            pin_memory=self.pin_memory,
            drop_last=self.drop_last and split == "train",
            generator=torch.Generator().manual_seed(self.seed),
            **kwargs,
        )

    def train_dataloader(self) -> DataLoader:
        return self._loader("train", shuffle=True)

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", shuffle=False)

    def test_dataloader(self) -> DataLoader:
        return self._loader("test", shuffle=False)
