"""Motion representation: the MC-Bench 322-dim layout, the Motion object and SMPL-X file IO."""

from motioncraft.motion.layout import (
    FPS,
    FRAME_DIM,
    LOCAL_PARTS,
    NUM_PARTS,
    PART_NAMES,
    PARTS,
    SLICES,
    BodyPart,
    dim_mask,
    merge_parts,
    part,
    part_mask,
    split_parts,
)
from motioncraft.motion.motion import MetaValue, Motion
from motioncraft.motion.resample import resample_motion, resampled_length
from motioncraft.motion.smplx_io import CONVENTIONS, detect_convention, load_motion, save_motion

__all__ = [
    "CONVENTIONS",
    "MetaValue",
    "Motion",
    "detect_convention",
    "load_motion",
    "resample_motion",
    "resampled_length",
    "save_motion",
    "FPS",
    "FRAME_DIM",
    "LOCAL_PARTS",
    "NUM_PARTS",
    "PART_NAMES",
    "PARTS",
    "SLICES",
    "BodyPart",
    "dim_mask",
    "merge_parts",
    "part",
    "part_mask",
    "split_parts",
]
