"""Stage 1: text-to-motion pre-training of the backbone as a LightningModule (DESIGN.md §3–§4)."""

from __future__ import annotations

import math
from typing import Any

import lightning as L
import torch
from torch import Tensor

from motioncraft.diffusion import GaussianDiffusion, condition_dropout, x0_loss
from motioncraft.errors import ConfigError, MotionCraftError
from motioncraft.models.config import BackboneConfig
from motioncraft.models.text_to_motion import TextToMotionModel


class NonFiniteLossError(MotionCraftError):
    """Training produced a NaN/inf loss; raised after the last good checkpoint was kept."""


class TextToMotion(L.LightningModule):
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
        captions: list[str | None] = list(batch["caption"])
        if self.training and self.hparams.cond_dropout > 0:
            keep = condition_dropout(b, self.hparams.cond_dropout, generator=generator).tolist()
            captions = [c if k else None for c, k in zip(captions, keep, strict=True)]
        text = self.model.encode_text(captions)
        pred = self.model(x_t, self.diffusion.model_timesteps(t), text, batch["frame_mask"])
        mse = x0_loss(pred, x0, batch["present"], batch["frame_mask"])
        aux = self.model.backbone.aux_loss
        return {"loss": mse + self.hparams.aux_loss_weight * aux, "mse": mse, "aux": aux}

    def training_step(self, batch: dict[str, Any], batch_idx: int) -> Tensor:
        out = self.diffusion_loss(batch)
        if not torch.isfinite(out["loss"]):
            raise NonFiniteLossError(
                f"non-finite training loss {out['loss'].item()} at global step {self.global_step} "
                f"(batch {batch_idx}, ids {list(batch.get('id', []))[:4]}); training stopped, "
                "the last saved checkpoint is intact"
            )
        b = batch["motion"].shape[0]
        self.log("train/loss", out["loss"], prog_bar=True, batch_size=b)
        self.log("train/mse", out["mse"], batch_size=b)
        if out["aux"].requires_grad or out["aux"].item() != 0:
            self.log("train/moe_aux", out["aux"], batch_size=b)
        return out["loss"]

    def _eval_step(self, batch: dict[str, Any], batch_idx: int, prefix: str) -> Tensor:
        # fixed noise per batch so validation curves compare like with like
        generator = torch.Generator(device=batch["motion"].device).manual_seed(1234 + batch_idx)
        out = self.diffusion_loss(batch, generator=generator)
        self.log(f"{prefix}/loss", out["loss"], prog_bar=True, batch_size=batch["motion"].shape[0], sync_dist=True)
        return out["loss"]

    def validation_step(self, batch: dict[str, Any], batch_idx: int) -> Tensor:
        return self._eval_step(batch, batch_idx, "val")

    def test_step(self, batch: dict[str, Any], batch_idx: int) -> Tensor:
        return self._eval_step(batch, batch_idx, "test")

    # -- optimisation -------------------------------------------------------------------
    def configure_optimizers(self) -> dict[str, Any]:
        params = [p for p in self.parameters() if p.requires_grad]
        optimizer = torch.optim.Adam(params, lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)
        total = max(1, int(self.trainer.estimated_stepping_batches))
        scheduler = torch.optim.lr_scheduler.LambdaLR(
            optimizer, cosine_with_warmup(total, self.hparams.warmup_steps, self.hparams.min_lr / self.hparams.lr)
        )
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "step"}}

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


def cosine_with_warmup(total_steps: int, warmup_steps: int, final_ratio: float):
    """LR multiplier: linear warm-up to 1, then cosine decay to ``final_ratio`` at ``total_steps``."""

    def factor(step: int) -> float:
        if warmup_steps > 0 and step < warmup_steps:
            return (step + 1) / warmup_steps
        span = max(1, total_steps - warmup_steps)
        progress = min(1.0, (step - warmup_steps) / span)
        return final_ratio + (1.0 - final_ratio) * 0.5 * (1.0 + math.cos(math.pi * progress))

    return factor
