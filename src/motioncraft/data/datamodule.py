"""The Lightning DataModule every recipe uses: a built dataset (or several) → windowed, normalised batches."""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import lightning as L
import numpy as np
import torch
from torch.utils.data import ConcatDataset, DataLoader, Dataset, DistributedSampler, Sampler

from motioncraft.data.stats import Normalizer, Stats
from motioncraft.data.store import SPLITS, MotionStore
from motioncraft.data.windows import FixedWindows, TextMotionWindows, collate, modality_windows
from motioncraft.errors import ConfigError
from motioncraft.plugins.registry import Registry

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.plugins.spec import ModalitySpec

#: the text-to-motion task: crops of whole sequences, no condition modality
TEXT_TASK = "t2m"
#: How training items are drawn (see :class:`MotionDataModule`).
Sampling = Literal["items", "sequence", "frame", "weighted"]
SAMPLING_MODES: tuple[str, ...] = ("items", "sequence", "frame", "weighted")


@dataclass(frozen=True)
class DatasetWeight:
    """How often ``weighted`` sampling draws one dataset's sequences: ``rate`` draws per sequence or per frame.

    The rates of all datasets are relative: ``{per: sequence, rate: 100}`` next to ``{per: sequence, rate: 2000}``
    draws each sequence of the second dataset 20 times as often as one of the first, whatever their sizes.
    """

    rate: float
    per: Literal["sequence", "frame"] = "sequence"


class MotionDataModule(L.LightningDataModule):
    """Batches from one or several built datasets (``data_dir``; several are concatenated, as in the paper's Mix).

    Without ``modality`` it crops ``[min_frames, max_frames]`` frames per sequence (text-to-motion). With
    ``modality`` (an installed plugin's name) it cuts fixed windows with that modality's features, through the
    dataset adapter of its spec (``dataset_ref``), ``window``/``stride`` defaulting to the spec's. ``task`` is
    kept as an alias: ``t2m``, or the task name a modality's spec declares (``task: s2g`` is ``modality:
    speech``); next to ``modality`` it changes nothing. Batches are dicts, see
    :func:`motioncraft.data.windows.collate`. With several
    datasets the statistics of their union are used (exact; :meth:`Stats.combine`).

    On one device the training order and every item's random crop depend only on ``seed`` and the epoch
    (:class:`ResumableShuffle`), and checkpoints record how far into its epoch a run got
    (:class:`ResumableLoader`), so a run resumed from a mid-epoch checkpoint sees exactly the batches an
    uninterrupted run would have seen. Under DDP the ``items`` order comes from Lightning's
    ``DistributedSampler`` (seeded by epoch; a mid-epoch resume restarts the epoch); the other modes split the
    same seeded draws between the ranks and resume exactly.
    """

    def __init__(
        self,
        data_dir: str | list[str],
        task: str | None = None,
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
        sampling: Sampling = "items",
        weights: Mapping[str, float | DatasetWeight] | None = None,
        *,
        _registry: Registry | None = None,
    ):
        super().__init__()
        spec = _modality_spec(task, modality, _registry)
        if batch_size < 1 or num_workers < 0:
            raise ConfigError(f"need batch_size >= 1 and num_workers >= 0, got {batch_size} and {num_workers}")
        dirs = [data_dir] if isinstance(data_dir, str | Path) else list(data_dir)
        if not dirs:
            raise ConfigError("data_dir must name at least one dataset folder")
        self.data_dirs = [Path(d) for d in dirs]
        #: the task name (``t2m`` or the modality's, for messages)
        self.task = TEXT_TASK if spec is None else spec.task_name
        self.batch_size = batch_size
        self.num_workers = num_workers
        self.min_frames = min_frames
        self.max_frames = max_frames
        self.spec = spec
        self.modality = None if spec is None else spec.name
        default_window, default_stride = (64, 64) if spec is None else (spec.window, spec.stride)
        self.window = default_window if window is None else window
        self.stride = default_stride if stride is None else stride
        self.seed = seed
        self.persistent_workers = (
            num_workers > 0 if persistent_workers is None else persistent_workers and num_workers > 0
        )
        self.pin_memory = pin_memory
        self.drop_last = drop_last
        if sampling not in SAMPLING_MODES:
            raise ConfigError(f"unknown sampling {sampling!r}; expected one of {', '.join(SAMPLING_MODES)}")
        if (sampling == "weighted") != (weights is not None):
            raise ConfigError("weights go with sampling='weighted' (and it needs them: one per dataset name)")
        self.sampling = sampling
        self.weights = None if weights is None else {str(k): _dataset_weight(k, v) for k, v in weights.items()}
        self.stores: list[MotionStore] = []
        self.stats: Stats | None = None
        self.normalizer: Normalizer | None = None
        self._datasets: dict[str, TextMotionWindows | FixedWindows | ConcatDataset] = {}
        self._train_sampler: ResumableShuffle | None = None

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
        if self.weights is not None:
            names = [s.name for s in stores]
            missing, unknown = sorted(set(names) - set(self.weights)), sorted(set(self.weights) - set(names))
            if missing or unknown or len(set(names)) != len(names):
                raise ConfigError(
                    f"weights must name each dataset once; datasets: {', '.join(names)}; weights: "
                    f"{', '.join(self.weights)}" + (f" (missing {', '.join(missing)})" if missing else "")
                )
        self.stats = stores[0].stats if len(stores) == 1 else Stats.combine([s.stats for s in stores])
        self.normalizer = Normalizer.from_stats(self.stats)
        self.stores = stores
        self._datasets = {split: self._make(split) for split in SPLITS}

    def item_weights(self, split: str = "train") -> np.ndarray | None:
        """Relative draw weight of every item of ``split`` under ``sampling``; None when all are drawn once."""
        self._require_setup()
        ds = self._datasets[split]
        parts = ds.datasets if isinstance(ds, ConcatDataset) else [ds]
        if self.sampling == "items":
            return None
        out = []
        for store, part in zip(self.stores, parts, strict=True):
            frames, per_sequence = _item_sequences(part)
            rule = (self.weights or {}).get(store.name, DatasetWeight(1.0, self.sampling))  # type: ignore[arg-type]
            unit = frames if rule.per == "frame" else np.ones_like(frames)
            out.append(rule.rate * unit / per_sequence)
        weights = np.concatenate(out) if out else np.zeros(0)
        return None if weights.size and np.all(weights == weights[0]) else weights

    def _make(self, split: str) -> TextMotionWindows | FixedWindows | ConcatDataset:
        parts: list[TextMotionWindows | FixedWindows] = []
        for store in self.stores:
            if self.spec is None:
                ds: TextMotionWindows | FixedWindows = TextMotionWindows(
                    store, split, self.min_frames, self.max_frames, normalizer=self.normalizer
                )
            else:
                adapter = None if self.spec.dataset_ref is None else self.spec.load_dataset_adapter()
                ds = modality_windows(
                    store, split, self.spec.name, self.window, self.stride, adapter=adapter, normalizer=self.normalizer
                )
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
        ds: TextMotionWindows | FixedWindows | ConcatDataset | SeededItems = self._datasets[split]
        if split == "train" and len(ds) == 0:
            names = ", ".join(str(d) for d in self.data_dirs)
            raise ConfigError(f"no {self.task} training items in {names} (all sequences too short or lacking features)")
        kwargs: dict[str, Any] = {}
        if self.num_workers > 0:
            kwargs["persistent_workers"] = self.persistent_workers
        trainer = self.trainer
        loader_class = DataLoader
        world, rank = (1, 0) if trainer is None else (trainer.world_size, trainer.global_rank)
        weights = self.item_weights(split) if shuffle else None
        if shuffle and (world == 1 or weights is not None):
            if weights is None:
                sampler = ResumableShuffle(len(ds), self.seed, self.batch_size, drop_last=self.drop_last)
            else:
                cls = WeightedShuffle if world == 1 else DistributedWeightedShuffle
                sampler = cls(
                    weights, self.seed, self.batch_size, drop_last=self.drop_last, num_replicas=world, rank=rank
                )
            self._train_sampler = sampler
            ds, shuffle, kwargs["sampler"] = SeededItems(ds), False, sampler
            loader_class = ResumableLoader
        return loader_class(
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

    # -- exact resume -------------------------------------------------------------------
    def on_before_batch_transfer(self, batch: Any, dataloader_idx: int) -> Any:
        # called once per batch the model trains on (not for batches Lightning merely prefetched)
        trainer = self.trainer
        if self._train_sampler is not None and trainer is not None and trainer.training:
            self._train_sampler.batches_done += 1
        return batch


class ResumableLoader(DataLoader):
    """A DataLoader over a :class:`ResumableShuffle` whose position Lightning keeps in checkpoints.

    Lightning saves ``state_dict()`` with every checkpoint and hands it back to ``load_state_dict`` before
    iterating again when a run is resumed.
    """

    sampler: ResumableShuffle

    def state_dict(self) -> dict[str, int]:
        return {"epoch": self.sampler.epoch, "batches_done": self.sampler.batches_done}

    def load_state_dict(self, state_dict: dict[str, int]) -> None:
        self.sampler.resume(int(state_dict["epoch"]), int(state_dict["batches_done"]))


class ResumableShuffle(Sampler[tuple[int, int]]):
    """A training order that is a pure function of ``(seed, epoch)`` and can start mid-epoch.

    Each epoch is a permutation drawn from a generator seeded by ``(seed, epoch)``; every index comes paired
    with the seed its item draws its random crop and caption from (see :class:`SeededItems`), so an item does
    not depend on the load order, the number of workers or an earlier interruption. Lightning calls
    :meth:`set_epoch` at each epoch start; :meth:`resume` skips the batches a checkpointed run already took.
    """

    def __init__(self, size: int, seed: int, batch_size: int, *, drop_last: bool = False):
        self.size, self.seed, self.batch_size = size, seed, batch_size
        self.batches_per_epoch = size // batch_size if drop_last else -(-size // batch_size)
        self.epoch = 0
        #: batches of ``epoch`` the model has trained on (counted by :class:`MotionDataModule`)
        self.batches_done = 0
        self._skip = 0

    def set_epoch(self, epoch: int) -> None:
        if epoch != self.epoch:
            self.epoch, self.batches_done, self._skip = epoch, 0, 0

    def resume(self, epoch: int, batches_done: int) -> None:
        """Continue ``epoch`` after its first ``batches_done`` batches (the next epoch if none are left)."""
        if batches_done >= self.batches_per_epoch:
            epoch, batches_done = epoch + 1, 0
        self.epoch, self.batches_done, self._skip = epoch, batches_done, batches_done

    def __len__(self) -> int:
        return self.size

    def __iter__(self) -> Iterator[tuple[int, int]]:
        skip, self._skip = self._skip * self.batch_size, 0
        generator = torch.Generator().manual_seed(mix_seeds(self.seed, self.epoch))
        order, item_seeds = self._epoch_items(generator)
        yield from zip(order[skip:].tolist(), item_seeds[skip:].tolist(), strict=True)

    def _epoch_items(self, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        """The epoch's item indices and the seed of each, drawn from ``generator``."""
        order = torch.randperm(self.size, generator=generator)
        return order, torch.randint(0, 2**62, (self.size,), generator=generator)


class WeightedShuffle(ResumableShuffle):
    """:class:`ResumableShuffle` over weighted draws: an epoch of ``len(weights)`` draws, item ``i`` about
    ``len(weights) * weights[i] / sum(weights)`` times, shuffled.

    Counts come from systematic sampling with one uniform offset per epoch (each item's count is the floor or
    the ceiling of its expected count, and the total is exact). With ``num_replicas > 1`` every rank computes
    the same draws (same seed and epoch), pads them to a multiple of the world size by repeating the first
    ones, and keeps every ``num_replicas``-th from position ``rank``.
    """

    def __init__(
        self,
        weights: Sequence[float] | np.ndarray,
        seed: int,
        batch_size: int,
        *,
        drop_last: bool = False,
        num_replicas: int = 1,
        rank: int = 0,
    ):
        w = np.asarray(weights, dtype=np.float64)
        if w.ndim != 1 or w.size == 0 or not np.isfinite(w).all() or (w < 0).any() or w.sum() <= 0:
            raise ConfigError("sampling weights must be finite, non-negative and not all zero")
        if not 0 <= rank < num_replicas:
            raise ConfigError(f"rank {rank} is not in 0..{num_replicas - 1}")
        self.weights, self.num_replicas, self.rank = w, num_replicas, rank
        self.num_samples = -(-w.size // num_replicas)  # draws per rank and epoch
        super().__init__(self.num_samples, seed, batch_size, drop_last=drop_last)
        self.shuffle = True  # read by tools that inspect a DistributedSampler

    def draws(self, generator: torch.Generator) -> torch.Tensor:
        """All ranks' draws of one epoch (item indices, shuffled)."""
        total = self.weights.size
        cum = np.cumsum(self.weights)
        cum = cum * (total / cum[-1])
        cum[-1] = total
        offset = float(torch.rand((), generator=generator, dtype=torch.float64))
        edges = np.floor(np.concatenate([[0.0], cum]) + offset)
        counts = (edges[1:] - edges[:-1]).astype(np.int64)
        drawn = torch.from_numpy(np.repeat(np.arange(total), counts))
        return drawn[torch.randperm(drawn.numel(), generator=generator)]

    def _epoch_items(self, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        drawn = self.draws(generator)
        seeds = torch.randint(0, 2**62, (drawn.numel(),), generator=generator)
        padded = self.num_samples * self.num_replicas
        if padded > drawn.numel():
            extra = padded - drawn.numel()
            drawn, seeds = torch.cat([drawn, drawn[:extra]]), torch.cat([seeds, seeds[:extra]])
        mine = slice(self.rank, padded, self.num_replicas)
        return drawn[mine], seeds[mine]


class DistributedWeightedShuffle(WeightedShuffle, DistributedSampler):
    """:class:`WeightedShuffle` for DDP: a ``DistributedSampler`` to Lightning, so it is used as is (each rank
    already draws its own share) instead of being wrapped in another distributed sampler."""


class SeededItems(Dataset):
    """``dataset[(index, seed)]``: item ``index`` drawn with torch's CPU generator seeded by ``seed``.

    The generator's previous state is restored afterwards, so loading data never perturbs the training RNG.
    """

    def __init__(self, dataset: Dataset):
        self.dataset = dataset

    def __len__(self) -> int:
        return len(self.dataset)  # type: ignore[arg-type]

    def __getitem__(self, key: tuple[int, int]) -> Any:
        index, seed = key
        state = torch.get_rng_state()
        try:
            torch.default_generator.manual_seed(seed)
            return self.dataset[index]
        finally:
            torch.set_rng_state(state)


def _modality_spec(task: str | None, modality: str | None, registry: Registry | None) -> ModalitySpec | None:
    """The spec of the modality asked for by ``modality`` or by a modality's ``task`` alias (None: text only),
    from ``registry`` (default: the installed plugins, discovered now)."""
    if modality is None and task in (None, TEXT_TASK):
        return None
    if registry is None:
        registry = Registry.discover()
    if modality is not None:
        return registry.get(modality)  # PluginError with the install hint
    by_task = {spec.task_name: spec for spec in registry.specs().values()}
    if task in by_task:
        return by_task[task]
    if isinstance(task, str) and task in registry.specs():
        return registry.get(task)
    known = ", ".join([TEXT_TASK, *sorted(by_task)])
    raise ConfigError(f"unknown task {task!r}; expected one of {known}, or name the features with modality: NAME")


def _dataset_weight(name: str, value: Any) -> DatasetWeight:
    if isinstance(value, DatasetWeight):
        rule = value
    elif isinstance(value, Mapping):
        try:
            rule = DatasetWeight(**value)
        except TypeError as exc:
            raise ConfigError(f"weights[{name!r}] must be a number or {{rate, per}}: {exc}") from None
    elif isinstance(value, int | float) and not isinstance(value, bool):
        rule = DatasetWeight(float(value))
    else:
        raise ConfigError(f"weights[{name!r}] must be a number or {{rate, per}}, got {value!r}")
    if not (rule.rate >= 0 and np.isfinite(rule.rate)) or rule.per not in ("sequence", "frame"):
        raise ConfigError(f"weights[{name!r}]: rate must be >= 0 and per 'sequence' or 'frame', got {rule}")
    return rule


def _item_sequences(ds: Dataset) -> tuple[np.ndarray, np.ndarray]:
    """Per item of a windows dataset: its sequence's frame count and how many items that sequence has."""
    sequences = ds.sequences  # type: ignore[attr-defined]
    frames = np.asarray([s.num_frames for s in sequences], dtype=np.float64)
    if isinstance(ds, FixedWindows):
        counts = (frames.astype(np.int64) - ds.window) // ds.stride + 1
        return np.repeat(frames, counts), np.repeat(counts, counts).astype(np.float64)
    return frames, np.ones_like(frames)


def mix_seeds(*values: int) -> int:
    """One well-mixed non-negative 63-bit seed from several integers."""
    return int(np.random.SeedSequence([v & 0xFFFF_FFFF_FFFF_FFFF for v in values]).generate_state(1, np.uint64)[0] >> 1)
