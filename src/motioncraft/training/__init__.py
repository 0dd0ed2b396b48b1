"""Training: LightningModules for stage 1 (text-to-motion), stage 2 (control branches) and distillation, and callbacks.

Importing this package is cheap; Lightning loads with the first name used (so ``motioncraft fit`` can refuse
a bad recipe before paying for it).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from motioncraft._lazy import lazy_exports

_LAZY = {
    "ExportModel": "motioncraft.training.callbacks",
    "StepProgressBar": "motioncraft.training.progress",
    "NonFiniteLossError": "motioncraft.training.diffusion",
    "cosine_with_warmup": "motioncraft.training.optim",
    "TextToMotionTraining": "motioncraft.training.text_to_motion",
    "ConsistencyDistillation": "motioncraft.training.distill",
    "ControlTraining": "motioncraft.training.control",
    "ExportBranch": "motioncraft.training.control",
    "feature_statistics": "motioncraft.training.control",
}

__all__ = sorted(_LAZY)

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.training.callbacks import ExportModel  # noqa: F401
    from motioncraft.training.control import ControlTraining, ExportBranch, feature_statistics  # noqa: F401
    from motioncraft.training.diffusion import NonFiniteLossError  # noqa: F401
    from motioncraft.training.distill import ConsistencyDistillation  # noqa: F401
    from motioncraft.training.optim import cosine_with_warmup  # noqa: F401
    from motioncraft.training.progress import StepProgressBar  # noqa: F401
    from motioncraft.training.text_to_motion import TextToMotionTraining  # noqa: F401


# checkpoints trained before the rename record the class as motioncraft.training.TextToMotion (``_class_path``)
_RENAMED = {"TextToMotion": "TextToMotionTraining"}

__getattr__, __dir__ = lazy_exports(__name__, _LAZY, _RENAMED)
