"""The diffusion stages' optimiser: Adam with linear warm-up and cosine decay, stepped per batch."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import torch
from torch import nn

if TYPE_CHECKING:
    from lightning.pytorch.utilities.types import OptimizerLRSchedulerConfig


def cosine_with_warmup(total_steps: int, warmup_steps: int, final_ratio: float) -> Callable[[int], float]:
    """LR multiplier: linear warm-up to 1, then cosine decay to ``final_ratio`` at ``total_steps``."""

    def factor(step: int) -> float:
        if warmup_steps > 0 and step < warmup_steps:
            return (step + 1) / warmup_steps
        span = max(1, total_steps - warmup_steps)
        progress = min(1.0, (step - warmup_steps) / span)
        return final_ratio + (1.0 - final_ratio) * 0.5 * (1.0 + math.cos(math.pi * progress))

    return factor


def adam_with_cosine(
    module: nn.Module, lr: float, min_lr: float, weight_decay: float, warmup_steps: int, total_steps: int | float
) -> OptimizerLRSchedulerConfig:
    """Lightning's ``configure_optimizers`` answer: Adam over ``module``'s trainable parameters, its learning rate
    warmed up over ``warmup_steps`` and decayed from ``lr`` to ``min_lr`` by ``total_steps`` (at least 1)."""
    params = [p for p in module.parameters() if p.requires_grad]
    optimizer = torch.optim.Adam(params, lr=lr, weight_decay=weight_decay)
    total = max(1, int(total_steps))
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, cosine_with_warmup(total, warmup_steps, min_lr / lr))
    return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "step"}}
