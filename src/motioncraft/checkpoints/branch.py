"""A control branch on disk, on its own: ``branch.json`` (plain data) + ``branch.safetensors`` (weights).

A branch file holds only the branch (condition encoder, input projection, block copies, zero
projections), never the backbone. ``branch.json`` records what is needed to rebuild and check it::

    format, format_version, motioncraft_version
    modality                      the modality name ("speech", "music", ...)
    plugin {distribution, version, api_version}
    backbone_id                   state_fingerprint of the backbone it was trained against
    num_blocks, cond_dim, part_dim, scale
    bridge                        "part" or "latent" (models.control_branch.BRIDGES; absent: "part")
    feature_dim, feature_rate, motion_fps
    encoder {class, args}         the plugin's encoder class ref and its constructor arguments
    config                        free-form training settings

:func:`load_branch` rebuilds the branch from the installed plugin's encoder class (looked up through the
plugin registry) and the base model's blocks, and loads the weights; nothing is unpickled.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch

from motioncraft import __version__
from motioncraft.checkpoints.bundle import load_state_strict, state_fingerprint
from motioncraft.checkpoints.files import FolderFormat, read_json_config, read_weights, write_folder
from motioncraft.errors import ConfigError, InputFileError, OutputExistsError, PluginError
from motioncraft.plugins.spec import PLUGIN_API_VERSION, SUPPORTED_API_VERSIONS

BRANCH_CONFIG = "branch.json"
BRANCH_WEIGHTS = "branch.safetensors"
FORMAT = "motioncraft.control_branch"
FORMAT_VERSION = 1
BRANCH_FOLDER = FolderFormat(
    BRANCH_CONFIG, BRANCH_WEIGHTS, FORMAT, FORMAT_VERSION, noun="control branch", short="branch", kind="control branch"
)

_REQUIRED = (
    "modality",
    "plugin",
    "backbone_id",
    "num_blocks",
    "cond_dim",
    "part_dim",
    "feature_dim",
    "feature_rate",
    "motion_fps",
    "encoder",
)


def save_branch(
    branch: Any,
    out_dir: str | Path,
    *,
    modality: str,
    plugin_distribution: str,
    plugin_version: str | None,
    backbone_id: str,
    config: dict[str, Any] | None = None,
    overwrite: bool = False,
) -> Path:
    """Write a :class:`~motioncraft.models.control_branch.ControlBranch` to folder ``out_dir``."""
    out_dir = Path(out_dir)
    for name in (BRANCH_CONFIG, BRANCH_WEIGHTS):
        if (out_dir / name).exists() and not overwrite:
            raise OutputExistsError("already holds a control branch (pass --overwrite to replace it)", path=out_dir)
    if branch.encoder_args is None:
        raise ConfigError(
            "the branch does not record its encoder's constructor arguments; build it with "
            "ControlBranch.for_modality or pass encoder_args= to ControlBranch.from_backbone"
        )
    args = dict(branch.encoder_args)
    meta = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "motioncraft_version": __version__,
        "modality": modality,
        "plugin": {"distribution": plugin_distribution, "version": plugin_version, "api_version": PLUGIN_API_VERSION},
        "backbone_id": backbone_id,
        "num_blocks": branch.num_blocks,
        "cond_dim": branch.cond_dim,
        "part_dim": branch.part_dim,
        "scale": branch.scale,
        "bridge": branch.bridge,
        "feature_dim": int(args.get("feature_dim", getattr(branch.encoder, "feature_dim", 0))),
        "feature_rate": branch.feature_rate,
        "motion_fps": branch.motion_fps,
        "encoder": {"class": branch.encoder_ref, "args": args},
        "config": dict(config or {}),
    }
    try:
        text = json.dumps(meta, indent=2, sort_keys=True, allow_nan=False) + "\n"
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"branch settings are not plain JSON data ({exc})") from None
    return write_folder(out_dir, BRANCH_FOLDER, branch, text, {"modality": modality, "backbone_id": backbone_id})


def read_branch_config(path: str | Path) -> tuple[Path, dict[str, Any]]:
    """``(branch folder, parsed branch.json)`` for a branch folder or its ``branch.json``."""
    folder, config = read_json_config(path, BRANCH_FOLDER)
    config_path = folder / BRANCH_CONFIG
    missing = [k for k in _REQUIRED if k not in config]
    if missing or not isinstance(config["plugin"], dict) or not isinstance(config["encoder"], dict):
        raise InputFileError(
            f"branch config is incomplete (missing {', '.join(missing) or 'plugin/encoder'})", path=config_path
        )
    return folder, config


def load_branch(
    path: str | Path,
    base: Any,
    *,
    registry: Any = None,
    device: str | torch.device | None = None,
    check_backbone: bool = True,
    compatible_backbone_ids: tuple[str, ...] = (),
) -> Any:
    """Rebuild the branch saved in ``path`` for ``base`` (a :class:`TextToMotionModel`).

    ``registry`` (a :class:`~motioncraft.plugins.registry.Registry`) defaults to the installed plugins.
    Raises :class:`PluginError` when the modality's plugin is missing or of another plugin API version,
    :class:`ConfigError` when the branch was trained on another backbone or on features of another
    dimension/rate than the installed plugin produces, :class:`InputFileError` for unreadable files.
    ``compatible_backbone_ids`` are further backbones the branch may have been trained on: a distilled model's
    teachers (its bundle's ``distilled.compatible_backbone_ids``), whose branches re-attach to it unchanged.
    The branch is returned in eval mode on ``device`` (default: the base model's).
    """
    from motioncraft.models.control_branch import ControlBranch

    folder, config = read_branch_config(path)
    config_path = folder / BRANCH_CONFIG
    modality = str(config["modality"])
    plugin = config["plugin"]
    dist = plugin.get("distribution")
    if plugin.get("api_version") not in SUPPORTED_API_VERSIONS:  # API 2 changed the spec's data, not the weights
        raise PluginError(
            f"branch was saved with plugin API version {plugin.get('api_version')}; this MotionCraft reads "
            f"{', '.join(map(str, SUPPORTED_API_VERSIONS))}",
            path=config_path,
        )
    spec = _installed_spec(modality, dist, plugin.get("version"), registry, config_path)
    trained = (int(config["feature_dim"]), float(config["feature_rate"]))
    installed = (int(spec.feature_dim), float(spec.feature_rate))
    if trained != installed:
        raise ConfigError(
            f"branch was trained on {modality} features of dim {trained[0]} at {trained[1]:g} Hz, but the installed "
            f"plugin produces dim {installed[0]} at {installed[1]:g} Hz "
            f"(the branch was saved with {dist} {plugin.get('version')})",
            path=config_path,
        )
    actual = state_fingerprint(base.backbone)
    if check_backbone and config["backbone_id"] not in (actual, *compatible_backbone_ids):
        raise ConfigError(
            f"branch was trained on backbone {config['backbone_id']}, but this model's backbone is {actual}; "
            "load the stage-1 model the branch was trained with",
            path=config_path,
        )
    args = dict(config["encoder"].get("args") or {})
    try:
        encoder = spec.load_encoder_class()(**args)
    except (TypeError, ValueError) as exc:
        raise ConfigError(
            f"the installed {modality} encoder ({spec.encoder_ref}) rejects the recorded arguments ({exc})",
            path=config_path,
        ) from None
    try:
        branch = ControlBranch.from_backbone(
            base.backbone,
            encoder,
            int(config["num_blocks"]),
            int(config["cond_dim"]),
            feature_rate=float(config["feature_rate"]),
            motion_fps=float(config["motion_fps"]),
            scale=float(config.get("scale", 1.0)),
            modality=modality,
            encoder_ref=spec.encoder_ref,
            encoder_args=args,
            backbone_id=str(config["backbone_id"]),
            bridge=str(config.get("bridge", "part")),
        )
    except ConfigError as exc:
        raise ConfigError(f"branch does not fit this backbone: {exc.reason}", path=config_path) from None
    state = read_weights(folder, BRANCH_FOLDER)
    weights = folder / BRANCH_WEIGHTS
    try:
        load_state_strict(branch, state, source=weights)
    except InputFileError as exc:
        raise InputFileError(
            f"{exc.reason} (saved with {dist} {plugin.get('version')}, installed encoder {spec.encoder_ref} "
            f"of plugin version {spec.version})",
            path=weights,
        ) from None
    if device is None:
        device = base.mean.device if hasattr(base, "mean") else "cpu"
    return branch.to(device).eval()


def _installed_spec(modality: str, dist: str | None, version: str | None, registry: Any, config_path: Path) -> Any:
    if registry is None:
        from motioncraft.plugins.registry import Registry

        registry = Registry.discover()
    if modality in registry.specs():
        return registry.get(modality)
    if any(r.name == modality for r in registry.records) or getattr(registry, "discovery_disabled", False):
        try:
            registry.get(modality)
        except PluginError as exc:
            raise PluginError(f"branch needs modality {modality!r}: {exc.reason}", path=config_path) from None
    saved = f" (the branch was saved with {version})" if version else ""
    hint = f"pip install {dist}{saved}" if dist else "install the plugin that provides it"
    raise PluginError(
        f"branch needs modality {modality!r}, which no installed plugin provides; {hint}",
        path=config_path,
    )
