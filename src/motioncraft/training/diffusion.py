"""What both diffusion training stages share: the steps, their loss logging and the optimiser."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import lightning as L
import torch
from torch import Tensor

from motioncraft.errors import MotionCraftError
from motioncraft.training.optim import adam_with_cosine

if TYPE_CHECKING:
    from lightning.fabric.utilities.data import AttributeDict
    from lightning.pytorch.utilities.types import OptimizerLRSchedulerConfig


def batch_captions(batch: dict[str, Any]) -> list[str | None]:
    """The batch's captions with ``None`` for sequences that have none (datasets give ``""``).

    A captionless sequence then trains as an unconditional row, like a caption dropped for guidance.
    """
    return [c if isinstance(c, str) and c.strip() else None for c in batch["caption"]]


class NonFiniteLossError(MotionCraftError):
    """Training produced a NaN/inf loss; raised after the last good checkpoint was kept."""


class DiffusionTraining(L.LightningModule):
    """Training, validation and test steps and the optimiser of a diffusion LightningModule.

    A subclass defines ``diffusion_loss(batch, generator=None) -> {"loss", "mse", "aux"[, "vel", "acc", "foot"]}``
    and saves the hyperparameters ``lr``, ``min_lr``, ``weight_decay`` and ``warmup_steps`` (:func:`adam_with_cosine`).
    Training stops with :class:`NonFiniteLossError` on a NaN/inf loss; validation and test draw fixed noise
    per batch.
    """

    if TYPE_CHECKING:
        # save_hyperparameters() in every subclass's __init__ stores them as an AttributeDict; Lightning's
        # property is typed wider (any MutableMapping), which would hide the attribute access
        @property
        def hparams(self) -> AttributeDict: ...

    def diffusion_loss(self, batch: dict[str, Any], generator: torch.Generator | None = None) -> dict[str, Tensor]:
        raise NotImplementedError(f"{type(self).__name__} must define diffusion_loss()")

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
        for term in ("vel", "acc", "foot"):  # the auxiliary terms a subclass computed
            if term in out:
                self.log(f"train/{term}", out[term], batch_size=b)
        return out["loss"]

    def _eval_step(self, batch: dict[str, Any], batch_idx: int, prefix: str) -> Tensor:
        # fixed noise per batch so validation curves compare like with like
        generator = torch.Generator(device=batch["motion"].device).manual_seed(1234 + batch_idx)
        out = self.diffusion_loss(batch, generator=generator)
        b = batch["motion"].shape[0]
        self.log(f"{prefix}/loss", out["loss"], prog_bar=True, batch_size=b, sync_dist=True)
        self.log(f"{prefix}/mse", out["mse"], batch_size=b, sync_dist=True)
        return out["loss"]

    def validation_step(self, batch: dict[str, Any], batch_idx: int) -> Tensor:
        return self._eval_step(batch, batch_idx, "val")

    def test_step(self, batch: dict[str, Any], batch_idx: int) -> Tensor:
        return self._eval_step(batch, batch_idx, "test")

    def configure_optimizers(self) -> OptimizerLRSchedulerConfig:
        hp = self.hparams
        total = self.trainer.estimated_stepping_batches
        return adam_with_cosine(self, hp.lr, hp.min_lr, hp.weight_decay, hp.warmup_steps, total)
