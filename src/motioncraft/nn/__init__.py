"""Neural-network building blocks shared by the core and the modality plugins."""

from motioncraft.nn.temporal import (
    FrameGroupNorm,
    ResidualConv,
    TemporalConvEncoder,
    align_to_motion,
    check_encoder_inputs,
    default_motion_frames,
)

__all__ = [
    "FrameGroupNorm",
    "ResidualConv",
    "TemporalConvEncoder",
    "align_to_motion",
    "check_encoder_inputs",
    "default_motion_frames",
]
