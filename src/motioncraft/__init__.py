"""MotionCraft: whole-body motion generation from text, speech and music.

Importing the package is cheap: heavy submodules (torch models, Lightning) load on first use.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_LAZY = {
    "MotionCraftError": "motioncraft.errors",
}

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.errors import MotionCraftError  # noqa: F401


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'motioncraft' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])
