"""Modality plugins: the ``ModalitySpec`` contract and the entry-point registry.

The registry names are loaded on first access so that importing the spec module (what every plugin's
``spec.py`` does) stays free of ``importlib.metadata``.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from motioncraft.plugins.spec import PLUGIN_API_VERSION, BranchDefaults, ModalitySpec, resolve_ref

_REGISTRY_NAMES = frozenset(
    {"PluginRecord", "PluginStatus", "Registry", "diagnose", "get_modality", "list_plugins", "install_hint"}
)

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.plugins.registry import (  # noqa: F401
        PluginRecord,
        PluginStatus,
        Registry,
        diagnose,
        get_modality,
        install_hint,
        list_plugins,
    )

__all__ = ["PLUGIN_API_VERSION", "BranchDefaults", "ModalitySpec", "resolve_ref", *sorted(_REGISTRY_NAMES)]


def __getattr__(name: str) -> Any:
    if name in _REGISTRY_NAMES:
        return getattr(importlib.import_module("motioncraft.plugins.registry"), name)
    raise AttributeError(f"module 'motioncraft.plugins' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_REGISTRY_NAMES])
