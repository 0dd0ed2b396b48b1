"""A trained model on disk: ``config.json`` (plain data) + ``model.safetensors`` (weights).

The model is rebuilt from the config by its own constructor; nothing is unpickled. The config
carries a fingerprint of the backbone weights so that control branches can check they are attached
to the backbone they were trained against.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

from motioncraft import __version__
from motioncraft.errors import ConfigError, InputFileError
from motioncraft.io.atomic import atomic_path, atomic_write_text

BUNDLE_CONFIG = "config.json"
BUNDLE_WEIGHTS = "model.safetensors"
FORMAT = "motioncraft.text_to_motion"
FORMAT_VERSION = 1


def state_fingerprint(module: nn.Module) -> str:
    """A short SHA-256 over a module's state (names, shapes, dtypes and values)."""
    digest = hashlib.sha256()
    for name, tensor in sorted(module.state_dict().items()):
        t = tensor.detach().cpu().contiguous()
        digest.update(f"{name}|{tuple(t.shape)}|{t.dtype}|".encode())
        digest.update(t.reshape(-1).view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    return digest.hexdigest()[:16]


def save_model(model: nn.Module, out_dir: str | Path, *, extra: dict[str, Any] | None = None, overwrite: bool = False) -> Path:
    """Write ``model`` (a :class:`~motioncraft.models.text_to_motion.TextToMotionModel`) as a bundle folder."""
    out_dir = Path(out_dir)
    for name in (BUNDLE_CONFIG, BUNDLE_WEIGHTS):
        if (out_dir / name).exists() and not overwrite:
            raise ConfigError("already holds a model (pass --overwrite to replace it)", path=out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    config = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "motioncraft_version": __version__,
        "model": model.config(),
        "backbone_id": state_fingerprint(model.backbone),
        **(extra or {}),
    }
    with atomic_path(out_dir / BUNDLE_WEIGHTS) as tmp:
        save_file(state, str(tmp), metadata={"format": FORMAT, "backbone_id": config["backbone_id"]})
    # the config is written last: a folder without it is not a model
    atomic_write_text(out_dir / BUNDLE_CONFIG, json.dumps(config, indent=2, sort_keys=True) + "\n")
    return out_dir


def read_bundle_config(path: str | Path) -> tuple[Path, dict[str, Any]]:
    """``(bundle folder, parsed config.json)`` for a bundle folder or its config file."""
    path = Path(path)
    folder = path.parent if path.name == BUNDLE_CONFIG else path
    config_path = folder / BUNDLE_CONFIG
    if not folder.exists():
        raise InputFileError("model not found", path=folder)
    if not config_path.is_file():
        raise InputFileError(f"not a MotionCraft model folder (no {BUNDLE_CONFIG})", path=folder)
    try:
        config = json.loads(config_path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputFileError(f"model config is not valid JSON ({exc})", path=config_path) from None
    if not isinstance(config, dict) or config.get("format") != FORMAT:
        raise InputFileError(f"not a MotionCraft text-to-motion model config (format != {FORMAT!r})", path=config_path)
    if config.get("format_version") != FORMAT_VERSION:
        raise InputFileError(
            f"model format version {config.get('format_version')} is not supported (expected {FORMAT_VERSION})",
            path=config_path,
        )
    return folder, config


def load_model(path: str | Path, *, device: str | torch.device = "cpu"):
    """Rebuild a trained :class:`TextToMotionModel` from a bundle folder (or its ``config.json``)."""
    from motioncraft.models.text_to_motion import TextToMotionModel

    folder, config = read_bundle_config(path)
    weights = folder / BUNDLE_WEIGHTS
    if not weights.is_file():
        raise InputFileError(f"model weights missing ({BUNDLE_WEIGHTS})", path=folder)
    try:
        model = TextToMotionModel.from_config(config["model"])
    except (KeyError, TypeError) as exc:
        raise InputFileError(f"model config is incomplete ({exc})", path=folder / BUNDLE_CONFIG) from None
    try:
        state = load_file(str(weights))
    except (SafetensorError, OSError, ValueError) as exc:
        raise InputFileError(f"cannot read weights ({exc})", path=weights) from None
    load_state_strict(model, state, source=weights)
    return model.to(device).eval()


def load_state_strict(model: nn.Module, state: dict[str, torch.Tensor], *, source: str | Path) -> None:
    """``load_state_dict`` whose mismatch errors say which tensors differ, in one line."""
    own = model.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    shapes = [f"{k} {tuple(state[k].shape)} vs {tuple(v.shape)}" for k, v in own.items() if k in state and state[k].shape != v.shape]
    if missing or unexpected or shapes:
        parts = []
        if shapes:
            parts.append(f"{len(shapes)} tensor(s) of another shape (e.g. {shapes[0]})")
        if missing:
            parts.append(f"{len(missing)} missing (e.g. {missing[0]})")
        if unexpected:
            parts.append(f"{len(unexpected)} unexpected (e.g. {unexpected[0]})")
        raise InputFileError(
            "weights do not fit this model's size or layout: " + "; ".join(parts), path=source
        )
    model.load_state_dict(state, strict=True)
