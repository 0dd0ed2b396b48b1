"""Saved folders of plain-JSON config + safetensors weights: reading and writing them with one-line errors.

Model bundles, control branches and evaluators share the layout and differ in their file names, format
tag and the words their errors use, which a :class:`FolderFormat` holds.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

from motioncraft.errors import InputFileError
from motioncraft.io.atomic import atomic_path, atomic_write_text


@dataclass(frozen=True)
class FolderFormat:
    """A saved folder's files and format, and the nouns of its error messages.

    ``noun`` names the folder (``"control branch"``: "control branch not found", "not a MotionCraft control
    branch folder"); ``short`` prefixes its parts ("branch config is not valid JSON", "branch weights
    missing", "branch format version ..."); ``kind`` names the config ("not a MotionCraft control branch
    config").
    """

    config_file: str
    weights_file: str
    format: str
    version: int
    noun: str
    short: str
    kind: str


def read_json_config(path: str | Path, fmt: FolderFormat) -> tuple[Path, dict[str, Any]]:
    """``(folder, parsed config)`` for a folder of format ``fmt`` or its config file; format errors name the file."""
    path = Path(path)
    folder = path.parent if path.name == fmt.config_file else path
    config_path = folder / fmt.config_file
    if not folder.exists():
        raise InputFileError(f"{fmt.noun} not found", path=folder)
    if not config_path.is_file():
        raise InputFileError(f"not a MotionCraft {fmt.noun} folder (no {fmt.config_file})", path=folder)
    try:
        config = json.loads(config_path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputFileError(f"{fmt.short} config is not valid JSON ({exc})", path=config_path) from None
    if not isinstance(config, dict) or config.get("format") != fmt.format:
        raise InputFileError(f"not a MotionCraft {fmt.kind} config (format != {fmt.format!r})", path=config_path)
    if config.get("format_version") != fmt.version:
        raise InputFileError(
            f"{fmt.short} format version {config.get('format_version')} is not supported (expected {fmt.version})",
            path=config_path,
        )
    return folder, config


def read_weights(folder: Path, fmt: FolderFormat) -> dict[str, torch.Tensor]:
    """The tensors of ``folder``'s weights file; a missing or unreadable file is an :class:`InputFileError`."""
    weights = folder / fmt.weights_file
    if not weights.is_file():
        raise InputFileError(f"{fmt.short} weights missing ({fmt.weights_file})", path=folder)
    try:
        return load_file(str(weights))
    except (SafetensorError, OSError, ValueError) as exc:
        raise InputFileError(f"cannot read weights ({exc})", path=weights) from None


def write_folder(
    out_dir: Path, fmt: FolderFormat, module: nn.Module, config_text: str, metadata: dict[str, str]
) -> Path:
    """Write ``module``'s state as the weights file, then ``config_text`` as the config file, each atomically.

    The config goes last: a folder without it is not a saved ``fmt.noun``. Existence checks are the caller's.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().contiguous() for k, v in module.state_dict().items()}
    with atomic_path(out_dir / fmt.weights_file) as tmp:
        save_file(state, str(tmp), metadata={"format": fmt.format, **metadata})
    atomic_write_text(out_dir / fmt.config_file, config_text)
    return out_dir
