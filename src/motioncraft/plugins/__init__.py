"""Modality plugins: the ``ModalitySpec`` contract and the entry-point registry."""

from motioncraft.plugins.spec import PLUGIN_API_VERSION, BranchDefaults, ModalitySpec, resolve_ref

__all__ = ["PLUGIN_API_VERSION", "BranchDefaults", "ModalitySpec", "resolve_ref"]
