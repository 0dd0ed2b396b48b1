"""Datasets: the on-disk format (:mod:`.store`), load-time windows (:mod:`.windows`), the Lightning DataModule
(:mod:`.datamodule`) and the dataset builders (:mod:`.builders`).

Attributes load lazily so that reading a dataset's manifest never imports torch or Lightning.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from motioncraft._lazy import lazy_exports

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
    "DatasetWeight": "motioncraft.data.datamodule",
    "BUILDERS": "motioncraft.data.builders",
    "load_builder": "motioncraft.data.builders",
    "build_mix": "motioncraft.data.builders",
    "progress_iter": "motioncraft.data.progress",
}

__all__ = sorted(_LAZY)

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.data.builders import BUILDERS, build_mix, load_builder  # noqa: F401
    from motioncraft.data.datamodule import DatasetWeight, MotionDataModule  # noqa: F401
    from motioncraft.data.progress import progress_iter  # noqa: F401
    from motioncraft.data.stats import Normalizer, Stats  # noqa: F401
    from motioncraft.data.store import DatasetWriter, MotionStore, SequenceInfo  # noqa: F401
    from motioncraft.data.windows import FixedWindows, ModalityWindows, TextMotionWindows, collate  # noqa: F401


__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
