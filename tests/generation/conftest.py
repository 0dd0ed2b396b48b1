"""A tiny model bundle and speech/music branches on disk, for the generation tests."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from torch import nn

from motioncraft.checkpoints import save_model, state_fingerprint
from motioncraft.checkpoints.branch import save_branch
from motioncraft.models.config import BackboneConfig
from motioncraft.models.control_branch import ControlBranch
from motioncraft.models.text_to_motion import TextToMotionModel
from motioncraft.plugins.registry import Registry

TEXT = {"backend": {"name": "minilm"}, "width": 32, "num_layers": 1, "num_heads": 2, "dropout": 0.0, "ff_dim": 64}


def _randomize(module: nn.Module, seed: int) -> nn.Module:
    """Non-zero weights everywhere (zero-init projections included) so every input matters."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in module.parameters():
            p.copy_(torch.randn(p.shape, generator=g) * 0.1)
    return module


@pytest.fixture(scope="session")
def model_dir(tmp_path_factory) -> Path:
    torch.manual_seed(0)
    config = BackboneConfig.named("tiny", num_layers=2, part_dim=16, ff_dim=32, num_heads=2, moe_placement="none", max_frames=64)
    model = TextToMotionModel(config, dict(TEXT))
    folder = tmp_path_factory.mktemp("bundle") / "model"
    save_model(model, folder, extra={"diffusion": {"num_steps": 1000, "beta_start": 1e-4, "beta_end": 0.02}})
    return folder


@pytest.fixture(scope="session")
def branch_dirs(model_dir, tmp_path_factory) -> dict[str, Path]:
    from motioncraft.checkpoints import load_model

    base = load_model(model_dir)
    registry = Registry.discover()
    out = {}
    for i, name in enumerate(("speech", "music")):
        record = next(r for r in registry.records if r.name == name)
        branch = _randomize(ControlBranch.for_modality(base.backbone, record.spec, cond_dim=16), seed=10 + i)
        folder = tmp_path_factory.mktemp(f"branch-{name}") / "branch"
        save_branch(
            branch, folder, modality=name, plugin_distribution=record.distribution, plugin_version=record.version,
            backbone_id=state_fingerprint(base.backbone), config={"run": {"window": 48}},
        )
        out[name] = folder
    return out
