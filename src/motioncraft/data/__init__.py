"""Datasets: the on-disk format (:mod:`.store`), load-time windows (:mod:`.windows`), the Lightning DataModule
(:mod:`.datamodule`) and the dataset builders (:mod:`.builders`).

Attributes load lazily so that reading a dataset's manifest never imports torch or Lightning.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

_LAZY = {
    "DatasetWriter": "motioncraft.data.store",
    "MotionStore": "motioncraft.data.store",
    "SequenceInfo": "motioncraft.data.store",
    "Stats": "motioncraft.data.stats",
    "Normalizer": "motioncraft.data.stats",
    "TextMotionWindows": "motioncraft.data.windows",
    "FixedWindows": "motioncraft.data.windows",
    "ModalityWindows": "motioncraft.data.windows",
    "collate": "motioncraft.data.windows",
    "MotionDataModule": "motioncraft.data.datamodule",
    "BUILDERS": "motioncraft.data.builders",
    "load_builder": "motioncraft.data.builders",
    "build_mix": "motioncraft.data.builders",
    "progress_iter": "motioncraft.data.progress",
}

__all__ = sorted(_LAZY)

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.data.builders import BUILDERS, build_mix, load_builder  # noqa: F401
    from motioncraft.data.datamodule import MotionDataModule  # noqa: F401
    from motioncraft.data.progress import progress_iter  # noqa: F401
    from motioncraft.data.stats import Normalizer, Stats  # noqa: F401
    from motioncraft.data.store import DatasetWriter, MotionStore, SequenceInfo  # noqa: F401
    from motioncraft.data.windows import FixedWindows, ModalityWindows, TextMotionWindows, collate  # noqa: F401


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'motioncraft.data' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])
