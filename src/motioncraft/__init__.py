"""MotionCraft: whole-body motion generation from text, speech and music.

Importing the package is cheap: heavy submodules (torch models, Lightning) load on first use.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_LAZY = {
    "MotionCraftError": "motioncraft.errors",
    "Motion": "motioncraft.motion.motion",
    "MotionCraft": "motioncraft.generation.pipeline",
    "load": "motioncraft.generation.pipeline",
    "load_motion": "motioncraft.motion.smplx_io",
}

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.errors import MotionCraftError  # noqa: F401
    from motioncraft.generation.pipeline import MotionCraft, load  # noqa: F401
    from motioncraft.motion.motion import Motion  # noqa: F401
    from motioncraft.motion.smplx_io import load_motion  # noqa: F401


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'motioncraft' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])
