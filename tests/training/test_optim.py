"""adam_with_cosine: Adam over the trainable parameters, warm-up then cosine decay from lr to min_lr."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from motioncraft.training.optim import adam_with_cosine


def test_only_trainable_parameters_and_the_lr_follows_warmup_then_cosine() -> None:
    net = nn.Sequential(nn.Linear(2, 3), nn.Linear(3, 1))
    net[0].requires_grad_(False)
    config = adam_with_cosine(net, lr=2e-4, min_lr=2e-5, weight_decay=0.01, warmup_steps=4, total_steps=20.0)
    optimizer, scheduler = config["optimizer"], config["lr_scheduler"]["scheduler"]
    assert isinstance(optimizer, torch.optim.Adam) and config["lr_scheduler"]["interval"] == "step"
    params = optimizer.param_groups[0]["params"]
    assert [id(p) for p in params] == [id(p) for p in net[1].parameters()]
    assert optimizer.param_groups[0]["weight_decay"] == 0.01
    lrs = []
    for _ in range(25):
        lrs.append(optimizer.param_groups[0]["lr"])
        optimizer.step()
        scheduler.step()
    assert lrs[:4] == pytest.approx([5e-5, 1e-4, 1.5e-4, 2e-4])
    assert lrs[4] == pytest.approx(2e-4) and all(a >= b for a, b in zip(lrs[4:], lrs[5:], strict=False))
    assert lrs[20:] == pytest.approx([2e-5] * 5)


def test_a_run_shorter_than_one_step_still_decays_to_min_lr() -> None:
    net = nn.Linear(2, 1)
    config = adam_with_cosine(net, lr=1e-3, min_lr=1e-4, weight_decay=0.0, warmup_steps=0, total_steps=0)
    optimizer, scheduler = config["optimizer"], config["lr_scheduler"]["scheduler"]
    assert optimizer.param_groups[0]["lr"] == pytest.approx(1e-3)
    optimizer.step()
    scheduler.step()
    assert optimizer.param_groups[0]["lr"] == pytest.approx(1e-4)
