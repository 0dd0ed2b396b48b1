"""Lazy package exports (PEP 562): a package lists ``name -> module`` and each module is imported on first use.

    __getattr__, __dir__ = lazy_exports(__name__, {"TextToMotion": "motioncraft.training.text_to_motion"})

so ``import motioncraft.training`` stays cheap and ``motioncraft --help`` never pays for torch or Lightning.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(package: str, exports: Mapping[str, str]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module-level ``__getattr__`` and ``__dir__`` of ``package`` for the names in ``exports``."""

    def __getattr__(name: str) -> Any:
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(module), name)

    def __dir__() -> list[str]:
        return sorted({*vars(sys.modules[package]), *exports})

    return __getattr__, __dir__
