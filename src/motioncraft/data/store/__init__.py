"""The dataset folder every MotionCraft command reads: its format, the writer that builds it, the reader.

:mod:`~motioncraft.data.store.format` documents the files; :class:`DatasetWriter` builds a folder
(:mod:`~motioncraft.data.store.writer`) and :class:`MotionStore` opens one (:mod:`~motioncraft.data.store.reader`).
"""

from motioncraft.data.store.format import (
    AUDIO_DIR,
    FEATURES_DIR,
    FORMAT_NAME,
    FORMAT_VERSION,
    MANIFEST,
    MOTION,
    PARTIAL_SUFFIX,
    PRESENT,
    SEQUENCES,
    SPLITS,
    STATS,
    FeatureSpan,
    ModalityInfo,
    SequenceInfo,
    is_dataset_dir,
    partial_dir_of,
)
from motioncraft.data.store.reader import MotionStore
from motioncraft.data.store.writer import FEATURE_LENGTH_TOLERANCE, DatasetWriter

__all__ = [
    "AUDIO_DIR",
    "FEATURES_DIR",
    "FEATURE_LENGTH_TOLERANCE",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "MANIFEST",
    "MOTION",
    "PARTIAL_SUFFIX",
    "PRESENT",
    "SEQUENCES",
    "SPLITS",
    "STATS",
    "DatasetWriter",
    "FeatureSpan",
    "ModalityInfo",
    "MotionStore",
    "SequenceInfo",
    "is_dataset_dir",
    "partial_dir_of",
]
