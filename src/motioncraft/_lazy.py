"""Lazy package exports (PEP 562): a package lists ``name -> module`` and each module is imported on first use.

    __getattr__, __dir__ = lazy_exports(__name__, {"TextToMotionTraining": "motioncraft.training.text_to_motion"})

so ``import motioncraft.training`` stays cheap and ``motioncraft --help`` never pays for torch or Lightning.
``renamed`` maps a former name to its export: it still resolves (with a ``DeprecationWarning``) so that files
written before a rename, which name the class (a checkpoint's ``_class_path``, a saved recipe), keep loading.
"""

from __future__ import annotations

import importlib
import sys
import warnings
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(
    package: str, exports: Mapping[str, str], renamed: Mapping[str, str] | None = None
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module-level ``__getattr__`` and ``__dir__`` of ``package`` for the names in ``exports``."""
    renamed = dict(renamed or {})
    unknown = sorted(set(renamed.values()) - set(exports))
    if unknown:
        raise ValueError(f"{package}: renamed names must point at exports, not {', '.join(unknown)}")

    def __getattr__(name: str) -> Any:
        if name in renamed:
            new = renamed[name]
            warnings.warn(f"{package}.{name} was renamed {package}.{new}", DeprecationWarning, stacklevel=2)
            name = new
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(module), name)

    def __dir__() -> list[str]:
        return sorted({*vars(sys.modules[package]), *exports})

    return __getattr__, __dir__
