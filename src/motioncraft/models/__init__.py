"""The MotionCraft backbone: body-part tokens, MC-Attn blocks, mixture of experts, timestep conditioning."""

from motioncraft.models.backbone import MotionCraftBackbone, count_parameters, parameter_table, print_parameter_table
from motioncraft.models.config import PAPER_PARAMETERS, SIZES, BackboneConfig, clip_text_stack_parameters
from motioncraft.models.mc_attn import (
    DynamicGraph,
    MCAttnBlock,
    PartFeedForward,
    StaticGraph,
    TemporalAttention,
    TextContext,
)
from motioncraft.models.moe import MixtureOfExperts
from motioncraft.models.parts import PartDecoder, PartEncoder
from motioncraft.models.timestep import Stylization, TimestepEmbedder, sinusoidal_embedding

__all__ = [
    "PAPER_PARAMETERS",
    "SIZES",
    "BackboneConfig",
    "DynamicGraph",
    "MCAttnBlock",
    "MixtureOfExperts",
    "MotionCraftBackbone",
    "PartDecoder",
    "PartEncoder",
    "PartFeedForward",
    "StaticGraph",
    "Stylization",
    "TemporalAttention",
    "TextContext",
    "TimestepEmbedder",
    "clip_text_stack_parameters",
    "count_parameters",
    "parameter_table",
    "print_parameter_table",
    "sinusoidal_embedding",
]
