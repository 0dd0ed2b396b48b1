"""Callbacks the recipes use: export the trained model as safetensors + config when fit ends."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import lightning as L
from lightning.pytorch.utilities import rank_zero_only

from motioncraft.checkpoints import save_model


class ExportModel(L.Callback):
    """At the end of ``fit``, write the model as a bundle (``config.json`` + ``model.safetensors``).

    ``dirpath`` defaults to ``<trainer.default_root_dir>/model``. A module with ``bundle_extra()`` adds what it
    returns to the config (the distillation's schedule and ``distilled`` record); otherwise the schedule comes
    from its ``diffusion_steps``/``beta_start``/``beta_end`` hyperparameters. The bundle is what
    ``motioncraft.load`` and ``motioncraft generate --model`` read; it is rewritten at each fit end.
    """

    def __init__(self, dirpath: str | None = None):
        self.dirpath = dirpath

    def target(self, trainer: L.Trainer) -> Path:
        return Path(self.dirpath) if self.dirpath else Path(trainer.default_root_dir) / "model"

    @rank_zero_only
    def on_fit_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        model = getattr(pl_module, "model", None)
        if model is None or not hasattr(model, "config"):
            return
        extra: dict[str, Any] = {
            "training": {"global_step": int(trainer.global_step), "epoch": int(trainer.current_epoch)}
        }
        diffusion = getattr(pl_module, "diffusion", None)
        bundle_extra = getattr(pl_module, "bundle_extra", None)
        if callable(bundle_extra):  # a module that knows what its bundle records (e.g. a distilled student)
            extra.update(bundle_extra())
        elif diffusion is not None:
            h = pl_module.hparams
            extra["diffusion"] = {
                "num_steps": int(h["diffusion_steps"]),
                "beta_start": float(h["beta_start"]),
                "beta_end": float(h["beta_end"]),
            }
        height_loss_scale = getattr(pl_module, "height_loss_scale", 1.0)
        if height_loss_scale != 1.0:  # what a branch trained on this backbone prices its height by (root_height_std)
            extra["training"]["height_loss_scale"] = float(height_loss_scale)
        datamodule = getattr(trainer, "datamodule", None)
        if datamodule is not None and getattr(datamodule, "data_dirs", None):
            extra["training"]["data"] = [str(d) for d in datamodule.data_dirs]
        save_model(model, self.target(trainer), extra=extra, overwrite=True)
