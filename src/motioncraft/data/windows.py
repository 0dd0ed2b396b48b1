"""Training/evaluation windows cut from a :class:`~motioncraft.data.store.MotionStore` at load time.

One built dataset serves every recipe: text-to-motion crops (:class:`TextMotionWindows`) and fixed windows
over long speech/music sequences (:class:`FixedWindows`). Every item is a dict::

    motion     (F, 322) float32, normalised with the statistics (absent values are 0)
    present    (322,) bool        which values are real data (mask losses and metrics with it)
    num_frames int                F
    start      int                first frame of the window in its sequence
    caption    str                one of the sequence's captions ("" when it has none)
    cond       {modality: (T, D) float32}   condition features over the same time span, T = round(F * rate / 30)
    cond_mask  {modality: (T,) bool}        False where the features ran out (padding)
    id         str

Randomness (train crops, caption choice) draws from torch's random generator, which PyTorch seeds per
DataLoader worker and Lightning's ``seed_everything`` seeds globally; evaluation items are deterministic.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any, ClassVar

import numpy as np
import torch
from torch.nn.utils.rnn import pad_sequence
from torch.utils.data import Dataset

from motioncraft.data.stats import Normalizer
from motioncraft.data.store import MotionStore, SequenceInfo
from motioncraft.errors import ConfigError
from motioncraft.motion.layout import FPS


def feature_frames(num_motion_frames: int, rate: float, fps: float = FPS) -> int:
    """Feature frames spanning ``num_motion_frames`` motion frames: round(F * rate / fps), half up."""
    return int(math.floor(num_motion_frames * rate / fps + 0.5))


def crop_features(
    features: np.ndarray, start: int, num_frames: int, rate: float, fps: float = FPS
) -> tuple[np.ndarray, np.ndarray]:
    """Features over motion frames ``[start, start + num_frames)``, zero-padded where they run out, and its mask."""
    f0 = feature_frames(start, rate, fps)
    length = max(1, feature_frames(num_frames, rate, fps))
    chunk = np.asarray(features[f0 : f0 + length], dtype=np.float32)
    out = np.zeros((length, features.shape[1]), dtype=np.float32)
    out[: len(chunk)] = chunk
    mask = np.zeros(length, dtype=bool)
    mask[: len(chunk)] = True
    return out, mask


class _Windows(Dataset):
    """Shared item assembly: crop motion + aligned features, normalise, pick a caption."""

    def __init__(
        self,
        store: MotionStore,
        split: str,
        modalities: Sequence[str],
        *,
        train: bool | None,
        normalizer: Normalizer | None,
        normalize: bool,
    ):
        self.store = store
        self.split = split
        self.train = split == "train" if train is None else train
        self.modalities = tuple(modalities)
        missing = [m for m in self.modalities if m not in store.modalities]
        if missing:
            have = ", ".join(store.modalities) or "none"
            raise ConfigError(
                f"dataset {store.name!r} has no {', '.join(missing)} features (it has: {have})", path=store.path
            )
        self.normalizer = (normalizer or Normalizer.from_stats(store.stats)) if normalize else None
        #: how many sequences of the split were left out, by reason
        self.skipped: dict[str, int] = {}

    def _eligible(self, min_frames: int) -> list[SequenceInfo]:
        kept, short, lacking = [], 0, 0
        for s in self.store.split(self.split):
            if not all(m in s.features for m in self.modalities):
                lacking += 1
            elif s.num_frames < min_frames:
                short += 1
            else:
                kept.append(s)
        self.skipped = {"too_short": short, "missing_modality": lacking}
        return kept

    def _caption(self, s: SequenceInfo) -> str:
        if not s.captions:
            return ""
        if not self.train or len(s.captions) == 1:
            return s.captions[0]
        return s.captions[int(torch.randint(len(s.captions), ()).item())]

    def _item(self, s: SequenceInfo, start: int, length: int) -> dict[str, Any]:
        present = self.store.present(s)
        motion = np.array(self.store.motion(s)[start : start + length], dtype=np.float32)
        if self.normalizer is not None:
            motion = self.normalizer.normalize(motion, present)
        cond, cond_mask = {}, {}
        for m in self.modalities:
            feats, mask = crop_features(self.store.features(s, m), start, length, self.store.modalities[m].rate)
            cond[m], cond_mask[m] = torch.from_numpy(feats), torch.from_numpy(mask)
        return {
            "motion": torch.from_numpy(motion),
            "present": torch.from_numpy(present.copy()),
            "num_frames": length,
            "start": start,
            "caption": self._caption(s),
            "cond": cond,
            "cond_mask": cond_mask,
            "id": s.id,
        }


class TextMotionWindows(_Windows):
    """One item per sequence of at least ``min_frames``: a crop of ``[min_frames, max_frames]`` frames.

    Training items get a random length and start each time; evaluation items are the first
    ``min(num_frames, max_frames)`` frames. ``modalities`` optionally adds aligned condition features.
    """

    def __init__(
        self,
        store: MotionStore,
        split: str,
        min_frames: int = 40,
        max_frames: int = 196,
        *,
        train: bool | None = None,
        modalities: Sequence[str] = (),
        normalizer: Normalizer | None = None,
        normalize: bool = True,
    ):
        if not 1 <= min_frames <= max_frames:
            raise ConfigError(
                f"need 1 <= min_frames <= max_frames, got min_frames={min_frames}, max_frames={max_frames}"
            )
        super().__init__(store, split, modalities, train=train, normalizer=normalizer, normalize=normalize)
        self.min_frames, self.max_frames = min_frames, max_frames
        self.sequences = self._eligible(min_frames)

    def __len__(self) -> int:
        return len(self.sequences)

    def __getitem__(self, i: int) -> dict[str, Any]:
        s = self.sequences[i]
        longest = min(self.max_frames, s.num_frames)
        if self.train:
            length = int(torch.randint(self.min_frames, longest + 1, ()).item())
            start = int(torch.randint(s.num_frames - length + 1, ()).item())
        else:
            length, start = longest, 0
        return self._item(s, start, length)


class FixedWindows(_Windows):
    """Every window of ``window`` frames every ``stride`` frames, with the condition features of ``modality``.

    Paper settings: speech 64/64, music 120/30. Sequences shorter than one window or lacking the modality are
    skipped (counted in ``skipped``); the tail after the last full window is dropped.
    """

    def __init__(
        self,
        store: MotionStore,
        split: str,
        modality: str | Sequence[str],
        window: int = 64,
        stride: int = 64,
        *,
        train: bool | None = None,
        normalizer: Normalizer | None = None,
        normalize: bool = True,
    ):
        if window < 1 or stride < 1:
            raise ConfigError(f"window and stride must be positive, got window={window}, stride={stride}")
        modalities = (modality,) if isinstance(modality, str) else tuple(modality)
        super().__init__(store, split, modalities, train=train, normalizer=normalizer, normalize=normalize)
        self.window, self.stride = window, stride
        self.sequences = self._eligible(window)
        counts = np.array([(s.num_frames - window) // stride + 1 for s in self.sequences], dtype=np.int64)
        self._seq_of = np.repeat(np.arange(len(self.sequences)), counts)
        first = np.concatenate([[0], np.cumsum(counts)[:-1]]) if len(counts) else np.zeros(0, dtype=np.int64)
        self._start = (np.arange(int(counts.sum())) - np.repeat(first, counts)) * stride

    def __len__(self) -> int:
        return int(self._seq_of.shape[0])

    def __getitem__(self, i: int) -> dict[str, Any]:
        return self._item(self.sequences[int(self._seq_of[i])], int(self._start[i]), self.window)


class ModalityWindows(FixedWindows):
    """:class:`FixedWindows` of one modality, by default with that modality's window and stride.

    The dataset adapter a plugin's spec names in ``dataset_ref`` subclasses it and sets the class attributes
    ``modality``, ``default_window`` and ``default_stride``; ``window``/``stride`` left as None take them.
    ``MotionDataModule(modality=...)`` and ``motioncraft eval`` cut their windows with it (:func:`modality_windows`).
    """

    modality: ClassVar[str]
    default_window: ClassVar[int] = 64
    default_stride: ClassVar[int] = 64

    def __init__(
        self,
        store: MotionStore,
        split: str,
        window: int | None = None,
        stride: int | None = None,
        *,
        train: bool | None = None,
        normalizer: Normalizer | None = None,
        normalize: bool = True,
    ):
        window = self.default_window if window is None else window
        stride = self.default_stride if stride is None else stride
        super().__init__(
            store, split, self.modality, window, stride, train=train, normalizer=normalizer, normalize=normalize
        )


def modality_windows(
    store: MotionStore,
    split: str,
    modality: str,
    window: int,
    stride: int,
    *,
    adapter: Callable[..., Any] | None = None,
    train: bool | None = None,
    normalizer: Normalizer | None = None,
    normalize: bool = True,
) -> FixedWindows:
    """The fixed windows of ``modality``: cut by the plugin's dataset ``adapter`` (its spec's ``dataset_ref``,
    called ``adapter(store, split, window, stride, train=, normalizer=, normalize=)``) or, without one, by
    :class:`FixedWindows`. :class:`ConfigError` when the adapter returns something else than such windows."""
    if adapter is None:
        return FixedWindows(
            store, split, modality, window, stride, train=train, normalizer=normalizer, normalize=normalize
        )
    ds = adapter(store, split, window, stride, train=train, normalizer=normalizer, normalize=normalize)
    if not isinstance(ds, FixedWindows) or modality not in ds.modalities:
        name = getattr(adapter, "__qualname__", repr(adapter))
        raise ConfigError(
            f"the dataset adapter {name} of modality {modality!r} must return FixedWindows of {modality!r}"
        )
    return ds


def collate(items: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Batch items, zero-padding to the longest: adds ``frame_mask (B, F)`` and ``cond_mask {m: (B, T)}``."""
    if not items:
        raise ValueError("collate needs at least one item")
    lengths = torch.tensor([int(it["num_frames"]) for it in items], dtype=torch.long)
    motion = pad_sequence([it["motion"] for it in items], batch_first=True)
    frame_mask = torch.arange(motion.shape[1]).unsqueeze(0) < lengths.unsqueeze(1)
    cond, cond_mask = {}, {}
    for m in sorted({m for it in items for m in it["cond"]}):
        dim = next(it["cond"][m].shape[-1] for it in items if m in it["cond"])
        feats = [it["cond"].get(m, torch.zeros(1, dim)) for it in items]
        masks = [it["cond_mask"].get(m, torch.zeros(1, dtype=torch.bool)) for it in items]
        cond[m] = pad_sequence(feats, batch_first=True)
        cond_mask[m] = pad_sequence(masks, batch_first=True, padding_value=False)
    return {
        "motion": motion,
        "frame_mask": frame_mask,
        "present": torch.stack([it["present"] for it in items]),
        "num_frames": lengths,
        "start": torch.tensor([int(it["start"]) for it in items], dtype=torch.long),
        "caption": [it["caption"] for it in items],
        "cond": cond,
        "cond_mask": cond_mask,
        "id": [it["id"] for it in items],
    }
