"""Training: LightningModules for stage 1 (text-to-motion) and stage 2 (control branches), and their callbacks.

Importing this package is cheap; Lightning loads with the first name used (so ``motioncraft fit`` can refuse
a bad recipe before paying for it).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

_LAZY = {
    "ExportModel": "motioncraft.training.callbacks",
    "NonFiniteLossError": "motioncraft.training.diffusion",
    "cosine_with_warmup": "motioncraft.training.optim",
    "TextToMotion": "motioncraft.training.text_to_motion",
    "ControlTraining": "motioncraft.training.control",
    "ExportBranch": "motioncraft.training.control",
    "feature_statistics": "motioncraft.training.control",
}

__all__ = sorted(_LAZY)

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.training.callbacks import ExportModel  # noqa: F401
    from motioncraft.training.control import ControlTraining, ExportBranch, feature_statistics  # noqa: F401
    from motioncraft.training.diffusion import NonFiniteLossError  # noqa: F401
    from motioncraft.training.optim import cosine_with_warmup  # noqa: F401
    from motioncraft.training.text_to_motion import TextToMotion  # noqa: F401


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'motioncraft.training' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])
