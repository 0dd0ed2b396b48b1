"""Tiny models for tests: a stage-1 backbone of seconds' CPU and non-zero weights where training would put them.

from motioncraft.testing.models import tiny_base_model, randomize
base = tiny_base_model()                 # 2 blocks of 12 parts × 16, MiniLM + 1 text layer, eval mode
branch = randomize(ControlBranch(...))   # zero-initialised projections get random values, so tests can fail
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, TypeVar

if TYPE_CHECKING:  # pragma: no cover
    from torch import nn

    from motioncraft.models.text_to_motion import TextToMotionModel

__all__ = ["TINY_BACKBONE", "TINY_ENCODER", "TINY_TEXT", "randomize", "tiny_base_model"]

ModuleT = TypeVar("ModuleT", bound="nn.Module")

#: backbone overrides of the ``tiny`` size: 2 blocks of 12 × 16, no MoE, windows up to 64 frames
TINY_BACKBONE: Mapping[str, Any] = {
    "num_layers": 2,
    "part_dim": 16,
    "ff_dim": 32,
    "num_heads": 2,
    "moe_placement": "none",
    "max_frames": 64,
}
#: the text stack: the bundled MiniLM (frozen) and one trainable layer of width 32
TINY_TEXT: Mapping[str, Any] = {
    "backend": {"name": "minilm"},
    "width": 32,
    "num_layers": 1,
    "num_heads": 2,
    "dropout": 0.0,
    "ff_dim": 64,
}
#: a control-branch encoder of the same scale
TINY_ENCODER: Mapping[str, Any] = {"hidden_dim": 16, "num_layers": 1, "groups": 4, "dropout": 0.0}


def randomize(module: ModuleT, seed: int = 0, std: float = 0.2) -> ModuleT:
    """Give the all-zero parameters (zero-initialised projections) random values, as after training."""
    import torch

    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in module.parameters():
            if not p.any():
                p.copy_(torch.randn(p.shape, generator=gen) * std)
    return module


def tiny_base_model(seed: int = 0, **backbone: Any) -> TextToMotionModel:
    """A randomised tiny :class:`TextToMotionModel` in eval mode; ``backbone`` overrides :data:`TINY_BACKBONE`."""
    import torch

    from motioncraft.models.config import BackboneConfig
    from motioncraft.models.text_to_motion import TextToMotionModel

    torch.manual_seed(seed)
    model = TextToMotionModel(BackboneConfig.named("tiny", **{**TINY_BACKBONE, **backbone}), dict(TINY_TEXT))
    return randomize(model, seed).eval()
