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

__all__ = [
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
