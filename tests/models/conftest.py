"""Fixtures shared by the backbone tests (factories rather than imports: test folders are not packages)."""

from __future__ import annotations

from collections.abc import Callable

import pytest
import torch
from torch import nn

from motioncraft.models import BackboneConfig

#: A fast configuration: the real layout (322 values, 12 parts) but narrow and shallow.
SMALL = {
    "num_layers": 2,
    "part_dim": 16,
    "ff_dim": 32,
    "num_heads": 2,
    "text_dim": 24,
    "max_frames": 32,
    "num_experts": 4,
}


@pytest.fixture
def make_config() -> Callable[..., BackboneConfig]:
    def make(**overrides: object) -> BackboneConfig:
        return BackboneConfig.from_dict({**SMALL, **overrides})

    return make


@pytest.fixture
def randomize() -> Callable[[nn.Module], nn.Module]:
    """Give zero-initialised parameters (stylization gates, LayerNorm biases) random values, as after training.

    At initialisation every residual branch is switched off, so a test comparing two variants of a
    branch would pass trivially; randomising the gates makes such tests able to fail.
    """

    def apply(model: nn.Module, std: float = 0.2) -> nn.Module:
        gen = torch.Generator().manual_seed(1234)
        with torch.no_grad():
            for p in model.parameters():
                if not p.any():
                    p.copy_(torch.randn(p.shape, generator=gen) * std)
        return model

    return apply


@pytest.fixture
def inputs() -> dict[str, torch.Tensor]:
    """A batch of 2 clips of 16 frames with 5 text tokens (the first clip has 2 padded tokens)."""
    gen = torch.Generator().manual_seed(0)
    b, f, length = 2, 16, 5
    return {
        "x_t": torch.randn(b, f, 322, generator=gen),
        "t": torch.tensor([10, 700]),
        "text": torch.randn(b, length, SMALL["text_dim"], generator=gen),
        "text_mask": torch.tensor([[True, True, True, False, False], [True] * 5]),
    }
