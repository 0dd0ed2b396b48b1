"""Stage 1: text-to-motion pre-training of the backbone as a LightningModule (DESIGN.md §3–§4)."""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor

from motioncraft.data.datamodule import mix_seeds
from motioncraft.diffusion import GaussianDiffusion, condition_dropout, x0_loss
from motioncraft.errors import ConfigError
from motioncraft.models.config import BackboneConfig
from motioncraft.models.text_to_motion import TextToMotionModel
from motioncraft.training.diffusion import (
    DiffusionTraining,
    NonFiniteLossError,  # noqa: F401 - re-exported
    batch_captions,
)
from motioncraft.training.optim import cosine_with_warmup  # noqa: F401 - re-exported


class SeededSteps:
    """LightningModule mixin: seed torch's RNGs before each training step from (run seed, epoch, batch, rank).

    A step's timesteps, noise, condition dropout and dropout masks then depend only on where the step is in
    the run, not on what ran before it in this process, so a run resumed from a checkpoint continues exactly
    as the uninterrupted run would (ranks draw different noise). The run seed is torch's initial seed when
    fit starts, i.e. what ``seed_everything`` set.
    """

    _run_seed: int = 0

    def on_fit_start(self) -> None:
        self._run_seed = torch.initial_seed()
        super().on_fit_start()  # type: ignore[misc]

    def on_train_batch_start(self, batch: Any, batch_idx: int) -> int | None:
        epoch, rank = self.current_epoch, self.global_rank  # type: ignore[attr-defined]
        torch.manual_seed(mix_seeds(self._run_seed, epoch, batch_idx, rank))
        return super().on_train_batch_start(batch, batch_idx)  # type: ignore[misc]


class TextToMotion(SeededSteps, DiffusionTraining):
    """x0-prediction diffusion training of :class:`TextToMotionModel` on text–motion pairs.

    Every constructor argument is a plain value so recipes set them directly. ``size`` picks a named
    backbone (tiny, small, small-deep, medium, large); ``backbone`` overrides single fields of it
    (e.g. ``{static_graph: false}`` for the ablations). Optimiser: Adam with a cosine decay from ``lr``
    to ``min_lr`` over the run (the paper's 2e-4 → 2e-5), after ``warmup_steps`` of linear warm-up.
    """

    def __init__(
        self,
        size: str = "tiny",
        backbone: dict[str, Any] | None = None,
        text_backend: str = "minilm",
        text_width: int = 256,
        text_layers: int = 2,
        text_heads: int = 4,
        text_ff_dim: int = 1024,
        text_dropout: float = 0.1,
        diffusion_steps: int = 1000,
        beta_start: float = 1e-4,
        beta_end: float = 0.02,
        cond_dropout: float = 0.1,
        lr: float = 2e-4,
        min_lr: float = 2e-5,
        weight_decay: float = 0.0,
        warmup_steps: int = 0,
        aux_loss_weight: float = 0.01,
    ):
        super().__init__()
        if not 0.0 <= cond_dropout < 1.0:
            raise ConfigError(f"cond_dropout must be in [0, 1), got {cond_dropout}")
        if lr <= 0 or min_lr < 0 or min_lr > lr:
            raise ConfigError(f"need 0 <= min_lr <= lr and lr > 0, got lr={lr}, min_lr={min_lr}")
        self.save_hyperparameters()
        config = BackboneConfig.named(size, **dict(backbone or {}))
        text = {
            "backend": {"name": text_backend},
            "width": text_width,
            "num_layers": text_layers,
            "num_heads": text_heads,
            "dropout": text_dropout,
            "ff_dim": text_ff_dim,
        }
        self.model = TextToMotionModel(config, text)
        self.diffusion = GaussianDiffusion(num_steps=diffusion_steps, beta_start=beta_start, beta_end=beta_end)
        self._stats_installed = False

    # -- data statistics travel with the model ------------------------------------------
    def setup(self, stage: str) -> None:
        datamodule = getattr(self.trainer, "datamodule", None) if self._trainer is not None else None
        stats = getattr(datamodule, "stats", None)
        if stats is not None and not self._stats_installed and stage == "fit":
            self.model.set_statistics(
                torch.as_tensor(stats.mean), torch.as_tensor(stats.std), torch.as_tensor(stats.count) > 0
            )
            self._stats_installed = True

    # -- loss ---------------------------------------------------------------------------
    def diffusion_loss(self, batch: dict[str, Any], generator: torch.Generator | None = None) -> dict[str, Tensor]:
        x0: Tensor = batch["motion"]
        b = x0.shape[0]
        t = torch.randint(0, self.diffusion.num_steps, (b,), device=x0.device, generator=generator)
        noise = torch.randn(x0.shape, device=x0.device, dtype=x0.dtype, generator=generator)
        x_t = self.diffusion.q_sample(x0, t, noise)
        captions = batch_captions(batch)  # captionless sequences: unconditional rows
        if self.training and self.hparams.cond_dropout > 0:
            keep = condition_dropout(b, self.hparams.cond_dropout, generator=generator).tolist()
            captions = [c if k else None for c, k in zip(captions, keep, strict=True)]
        text = self.model.encode_text(captions)
        pred = self.model(x_t, self.diffusion.model_timesteps(t), text, batch["frame_mask"])
        mse = x0_loss(pred, x0, batch["present"], batch["frame_mask"])
        aux = self.model.backbone.aux_loss
        return {"loss": mse + self.hparams.aux_loss_weight * aux, "mse": mse, "aux": aux}

    # -- checkpoints --------------------------------------------------------------------
    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        saved = checkpoint.get("hyper_parameters", {})
        mine = dict(self.hparams)
        diffs = [
            f"{k}={saved[k]!r} (this recipe: {mine.get(k)!r})"
            for k in ("size", "backbone", "text_backend", "text_width", "text_layers", "text_heads", "text_ff_dim")
            if k in saved and saved[k] != mine.get(k)
        ]
        if diffs:
            raise ConfigError("checkpoint was trained with another model size or layout: " + ", ".join(diffs))
        self._stats_installed = True  # the checkpoint carries the statistics it was trained with
