from __future__ import annotations

import pytest
import torch

from motioncraft.errors import ConfigError
from motioncraft.training import cosine_with_warmup

from .conftest import clip_batch, tiny_module


def test_tiny_model_overfits_a_handful_of_clips():
    torch.manual_seed(0)
    module = tiny_module(lr=3e-3)
    batch = clip_batch(num=4, frames=40)
    optimizer = torch.optim.Adam([p for p in module.parameters() if p.requires_grad], lr=3e-3)

    def eval_loss() -> float:
        module.eval()
        with torch.no_grad():
            losses = [module.diffusion_loss(batch, torch.Generator().manual_seed(s))["mse"] for s in range(8)]
        module.train()
        return float(torch.stack(losses).mean())

    before = eval_loss()
    module.train()
    for _ in range(400):
        loss = module.diffusion_loss(batch)["loss"]
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    after = eval_loss()
    assert after < before / 10, (before, after)


def test_loss_covers_only_the_parts_the_dataset_has():
    module = tiny_module()
    batch = clip_batch(num=2)
    none_present = dict(batch, present=torch.zeros_like(batch["present"]))
    assert module.diffusion_loss(none_present, torch.Generator().manual_seed(0))["mse"].item() == 0.0
    padded = dict(batch, frame_mask=torch.zeros_like(batch["frame_mask"]))
    assert module.diffusion_loss(padded, torch.Generator().manual_seed(0))["mse"].item() == 0.0
    assert module.diffusion_loss(batch, torch.Generator().manual_seed(0))["mse"].item() > 0.0


def test_text_dropout_drops_roughly_the_requested_share(monkeypatch):
    module = tiny_module(cond_dropout=0.5)
    seen: list[list] = []
    original = module.model.encode_text

    def spy(captions):
        seen.append(list(captions))
        return original(captions)

    monkeypatch.setattr(module.model, "encode_text", spy)
    module.train()
    batch = clip_batch(num=4)
    batch["caption"] = ["a person waves"] * 4
    for _ in range(50):
        module.diffusion_loss(batch)
    dropped = sum(c is None for row in seen for c in row) / (50 * 4)
    assert 0.35 < dropped < 0.65


def test_cosine_schedule_goes_from_one_to_the_final_ratio():
    f = cosine_with_warmup(total_steps=100, warmup_steps=10, final_ratio=0.1)
    assert f(0) == pytest.approx(0.1)
    assert f(9) == pytest.approx(1.0)
    assert f(10) == pytest.approx(1.0)
    assert f(100) == pytest.approx(0.1)
    assert f(55) == pytest.approx(0.55)


def test_bad_hyperparameters_are_config_errors():
    with pytest.raises(ConfigError, match="cond_dropout"):
        tiny_module(cond_dropout=1.5)
    with pytest.raises(ConfigError, match="min_lr"):
        tiny_module(lr=1e-4, min_lr=1e-3)
    with pytest.raises(ConfigError, match="unknown backbone size"):
        tiny_module(size="huge")


def test_checkpoint_of_another_size_is_refused_with_the_difference():
    module = tiny_module()
    other = tiny_module(backbone={"num_layers": 2, "part_dim": 16, "ff_dim": 32, "num_heads": 2, "moe_placement": "none"})
    checkpoint = {"hyper_parameters": dict(other.hparams), "state_dict": other.state_dict()}
    with pytest.raises(ConfigError, match="num_layers"):
        module.on_load_checkpoint(checkpoint)


def test_a_sequence_without_caption_trains_as_an_unconditional_row(monkeypatch):
    # on 7fcffa7 the dataset's "" reached the text backend: "caption 1 is empty"
    module = tiny_module()
    seen: list[list] = []
    original = module.model.encode_text
    monkeypatch.setattr(module.model, "encode_text", lambda captions: seen.append(list(captions)) or original(captions))
    batch = clip_batch(num=3)
    batch["caption"] = ["a person waves", "", "  "]
    out = module.diffusion_loss(batch, torch.Generator().manual_seed(0))
    assert torch.isfinite(out["loss"]) and seen == [["a person waves", None, None]]
    out["loss"].backward()
