"""A trained model on disk: ``config.json`` (plain data) + ``model.safetensors`` (weights).

The model is rebuilt from the config by its own constructor; nothing is unpickled. The config
carries a fingerprint of the backbone weights so that control branches can check they are attached
to the backbone they were trained against.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch
from torch import nn

from motioncraft import __version__
from motioncraft.checkpoints.files import FolderFormat, read_json_config, read_weights, write_folder
from motioncraft.errors import ConfigError, InputFileError

if TYPE_CHECKING:
    from motioncraft.models.text_to_motion import TextToMotionModel

BUNDLE_CONFIG = "config.json"
BUNDLE_WEIGHTS = "model.safetensors"
FORMAT = "motioncraft.text_to_motion"
FORMAT_VERSION = 1
MODEL_FOLDER = FolderFormat(
    BUNDLE_CONFIG, BUNDLE_WEIGHTS, FORMAT, FORMAT_VERSION, noun="model", short="model", kind="text-to-motion model"
)


def state_fingerprint(module: nn.Module) -> str:
    """A short SHA-256 over a module's state (names, shapes, dtypes and values)."""
    digest = hashlib.sha256()
    for name, tensor in sorted(module.state_dict().items()):
        t = tensor.detach().cpu().contiguous()
        digest.update(f"{name}|{tuple(t.shape)}|{t.dtype}|".encode())
        digest.update(t.reshape(-1).view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    return digest.hexdigest()[:16]


def save_model(
    model: TextToMotionModel, out_dir: str | Path, *, extra: dict[str, Any] | None = None, overwrite: bool = False
) -> Path:
    """Write ``model`` (a :class:`~motioncraft.models.text_to_motion.TextToMotionModel`) as a bundle folder."""
    out_dir = Path(out_dir)
    for name in (BUNDLE_CONFIG, BUNDLE_WEIGHTS):
        if (out_dir / name).exists() and not overwrite:
            raise ConfigError("already holds a model (pass --overwrite to replace it)", path=out_dir)
    config = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "motioncraft_version": __version__,
        "model": model.config(),
        "backbone_id": state_fingerprint(model.backbone),
        **(extra or {}),
    }
    text = json.dumps(config, indent=2, sort_keys=True) + "\n"
    return write_folder(out_dir, MODEL_FOLDER, model, text, {"backbone_id": config["backbone_id"]})


def read_bundle_config(path: str | Path) -> tuple[Path, dict[str, Any]]:
    """``(bundle folder, parsed config.json)`` for a bundle folder or its config file."""
    return read_json_config(path, MODEL_FOLDER)


def load_model(path: str | Path, *, device: str | torch.device = "cpu") -> TextToMotionModel:
    """Rebuild a trained :class:`TextToMotionModel` from a bundle folder (or its ``config.json``)."""
    from motioncraft.models.text_to_motion import TextToMotionModel

    folder, config = read_bundle_config(path)
    state = read_weights(folder, MODEL_FOLDER)
    try:
        model = TextToMotionModel.from_config(config["model"])
    except (KeyError, TypeError) as exc:
        raise InputFileError(f"model config is incomplete ({exc})", path=folder / BUNDLE_CONFIG) from None
    load_state_strict(model, state, source=folder / BUNDLE_WEIGHTS)
    return model.to(device).eval()


def load_state_strict(model: nn.Module, state: dict[str, torch.Tensor], *, source: str | Path) -> None:
    """``load_state_dict`` whose mismatch errors say which tensors differ, in one line."""
    own = model.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    shapes = [
        f"{k} {tuple(state[k].shape)} vs {tuple(v.shape)}"
        for k, v in own.items()
        if k in state and state[k].shape != v.shape
    ]
    if missing or unexpected or shapes:
        parts = []
        if shapes:
            parts.append(f"{len(shapes)} tensor(s) of another shape (e.g. {shapes[0]})")
        if missing:
            parts.append(f"{len(missing)} missing (e.g. {missing[0]})")
        if unexpected:
            parts.append(f"{len(unexpected)} unexpected (e.g. {unexpected[0]})")
        raise InputFileError("weights do not fit this model's size or layout: " + "; ".join(parts), path=source)
    model.load_state_dict(state, strict=True)
