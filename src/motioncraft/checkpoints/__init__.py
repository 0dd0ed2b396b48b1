"""Saving and loading trained models: safetensors weights + a plain JSON config, never pickles."""

from motioncraft.checkpoints.bundle import (
    BUNDLE_CONFIG,
    BUNDLE_WEIGHTS,
    load_model,
    read_bundle_config,
    save_model,
    state_fingerprint,
)
from motioncraft.checkpoints.safe_load import load_lightning_checkpoint

__all__ = [
    "BUNDLE_CONFIG",
    "BUNDLE_WEIGHTS",
    "load_lightning_checkpoint",
    "load_model",
    "read_bundle_config",
    "save_model",
    "state_fingerprint",
]
from motioncraft.checkpoints.branch import (  # noqa: E402
    BRANCH_CONFIG,
    BRANCH_WEIGHTS,
    load_branch,
    read_branch_config,
    save_branch,
)

__all__ += ["BRANCH_CONFIG", "BRANCH_WEIGHTS", "load_branch", "read_branch_config", "save_branch"]
