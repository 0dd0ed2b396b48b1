"""Training the retrieval evaluator: the TMR loss, the LightningModule and the export callback.

``motioncraft fit --recipe eval/synth`` trains :class:`EvaluatorModule` on a built dataset and
:class:`ExportEvaluator` writes the evaluator folder at the end of ``fit``.

Loss (the paper's weights, as TMR): ``L_rec + 1e-5 L_KL + 1e-5 L_E + 0.1 L_NCE`` with

* ``L_rec``: smooth L1 of the motions decoded from the text latent and from the motion latent against the
  input, over valid frames and PRESENT values only (absent parts never train the decoder);
* ``L_KL``: TMR's four terms ``KL(q_t‖q_m) + KL(q_m‖q_t) + KL(q_m‖N) + KL(q_t‖N)`` (mean over values);
* ``L_E``: smooth L1 between the text and motion latents;
* ``L_NCE``: symmetric InfoNCE over the batch's cosine similarities at ``temperature`` (0.1), where pairs of
  different items whose captions have a sentence-embedding cosine above ``2 · threshold_selfsim − 1``
  (TMR's filtering, 0.8 → 0.6) are not used as negatives; identical captions, frequent in pseudo-captioned
  speech/music data, are therefore never pushed apart.

Latents are sampled (reparameterised) in training and are the means in validation.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import lightning as L
import torch
from lightning.pytorch.utilities import rank_zero_info, rank_zero_only
from torch import Tensor
from torch.nn import functional as F

from motioncraft.errors import ConfigError, MotionCraftError
from motioncraft.evaluation.evaluator import DatasetId, TextMotionEvaluator, dataset_id, save_evaluator
from motioncraft.evaluation.metrics import MultimodalDistance, RPrecision

if TYPE_CHECKING:
    from lightning.fabric.utilities.data import AttributeDict

__all__ = [
    "EvaluatorModule",
    "ExportEvaluator",
    "NonFiniteEvaluatorLoss",
    "info_nce",
    "kl_gaussians",
    "masked_smooth_l1",
    "retrieval_losses",
]


def kl_gaussians(q: tuple[Tensor, Tensor], p: tuple[Tensor, Tensor]) -> Tensor:
    """``KL(q ‖ p)`` of diagonal Gaussians given as ``(μ, log σ²)``, averaged over batch and dims (as TMR)."""
    (mu_q, logvar_q), (mu_p, logvar_p) = q, p
    ratio = logvar_q - logvar_p
    return (0.5 * (ratio.exp() + (mu_p - mu_q).pow(2) / logvar_p.exp() - 1.0 - ratio)).mean()


def info_nce(
    text: Tensor, motion: Tensor, sentence: Tensor | None = None, temperature: float = 0.1, threshold: float = 0.8
) -> Tensor:
    """Symmetric InfoNCE over ``(B, D)`` latents with TMR's filtering of near-duplicate captions (see module)."""
    sim = F.normalize(text, dim=-1) @ F.normalize(motion, dim=-1).T / temperature
    if sentence is not None and threshold:
        selfsim = sentence @ sentence.T
        eye = torch.eye(len(text), dtype=torch.bool, device=text.device)
        sim = sim.masked_fill((selfsim > 2 * threshold - 1) & ~eye, float("-inf"))
    labels = torch.arange(len(text), device=text.device)
    return 0.5 * (F.cross_entropy(sim, labels) + F.cross_entropy(sim.T, labels))


def masked_smooth_l1(pred: Tensor, target: Tensor, present: Tensor, frame_mask: Tensor) -> Tensor:
    """Smooth L1 averaged over valid frames × present values of ``(B, F, 322)`` motions."""
    w = frame_mask.to(pred.dtype)[..., None] * present.to(pred.dtype)[:, None, :]
    return (F.smooth_l1_loss(pred, target, reduction="none") * w).sum() / w.sum().clamp_min(1.0)


def retrieval_losses(
    model: TextMotionEvaluator,
    motion: Tensor,
    frame_mask: Tensor,
    present: Tensor,
    captions: list[str],
    *,
    weights: Mapping[str, float],
    temperature: float = 0.1,
    threshold_selfsim: float = 0.8,
    sample: bool = True,
) -> dict[str, Tensor]:
    """Every loss term, the weighted ``loss`` and the latents (``text_latent``, ``motion_latent``) of one batch.

    ``weights`` maps ``recons``, ``kl``, ``latent`` and ``contrastive`` to their weights.
    """
    t_mu, t_logvar, sentence = model.text_distribution(captions)
    m_mu, m_logvar = model.motion_distribution(motion, frame_mask, present)

    def draw(mu: Tensor, logvar: Tensor) -> Tensor:
        return mu + torch.randn_like(mu) * (0.5 * logvar).exp() if sample else mu

    t_z, m_z = draw(t_mu, t_logvar), draw(m_mu, m_logvar)
    recons = masked_smooth_l1(model.decode(t_z, frame_mask), motion, present, frame_mask) + masked_smooth_l1(
        model.decode(m_z, frame_mask), motion, present, frame_mask
    )
    t_dist, m_dist = (t_mu, t_logvar), (m_mu, m_logvar)
    normal = (torch.zeros_like(m_mu), torch.zeros_like(m_logvar))
    kl = kl_gaussians(t_dist, m_dist) + kl_gaussians(m_dist, t_dist) + kl_gaussians(m_dist, normal)
    kl = kl + kl_gaussians(t_dist, normal)
    latent = F.smooth_l1_loss(t_z, m_z)
    contrastive = info_nce(t_z, m_z, sentence, temperature, threshold_selfsim)
    terms = {"recons": recons, "kl": kl, "latent": latent, "contrastive": contrastive}
    loss = cast(Tensor, sum(weights[k] * v for k, v in terms.items()))  # a sum of tensors (terms is not empty)
    return {"loss": loss, **terms, "text_latent": t_mu, "motion_latent": m_mu}


class NonFiniteEvaluatorLoss(MotionCraftError):
    """Evaluator training produced a NaN/inf loss."""


class EvaluatorModule(L.LightningModule):
    """Train :class:`TextMotionEvaluator` on the text–motion pairs of a :class:`MotionDataModule` (task ``t2m``).

    Sizes default to TMR's (latent 256, feed-forward 1024, 6 layers, 4 heads, dropout 0.1; AdamW 1e-4). Items
    without a caption are left out of a batch. Validation logs the loss terms and, over the whole validation
    split, R-Precision top-1/2/3 (batches of 32) and MM-Dist of the ground-truth pairs (``val/top3`` etc.);
    with fewer than 32 validation pairs R-Precision is skipped with a warning and logged as NaN (a checkpoint
    monitoring ``val/top3`` then ranks such a validation last instead of failing).
    """

    if TYPE_CHECKING:
        # save_hyperparameters() in __init__ stores them as an AttributeDict; Lightning types the property wider
        @property
        def hparams(self) -> AttributeDict: ...

    def __init__(
        self,
        text_backend: str = "minilm",
        latent_dim: int = 256,
        ff_dim: int = 1024,
        num_layers: int = 6,
        num_heads: int = 4,
        dropout: float = 0.1,
        unit_embeddings: bool = True,
        lr: float = 1e-4,
        weight_decay: float = 0.0,
        recons_weight: float = 1.0,
        kl_weight: float = 1e-5,
        latent_weight: float = 1e-5,
        contrastive_weight: float = 0.1,
        temperature: float = 0.1,
        threshold_selfsim: float = 0.8,
        retrieval_batch: int = 32,
    ):
        super().__init__()
        if lr <= 0 or temperature <= 0:
            raise ConfigError(f"lr and temperature must be positive, got lr={lr}, temperature={temperature}")
        if not 0.0 <= threshold_selfsim <= 1.0:
            raise ConfigError(f"threshold_selfsim must be in [0, 1], got {threshold_selfsim}")
        self.save_hyperparameters()
        self.model = TextMotionEvaluator(
            text_backend, latent_dim, ff_dim, num_layers, num_heads, dropout, unit_embeddings=unit_embeddings
        )
        self.weights = {
            "recons": recons_weight,
            "kl": kl_weight,
            "latent": latent_weight,
            "contrastive": contrastive_weight,
        }
        self.val_rprecision = RPrecision(batch_size=retrieval_batch)
        self.val_mm_dist = MultimodalDistance()
        self._from_checkpoint = False

    # -- the data's statistics and identity travel with the evaluator ----------------------
    def setup(self, stage: str) -> None:
        datamodule = getattr(self.trainer, "datamodule", None) if self._trainer is not None else None
        if stage != "fit" or self._from_checkpoint or datamodule is None:
            return
        if getattr(datamodule, "stats", None) is not None:
            self.model.set_statistics(torch.as_tensor(datamodule.stats.mean), torch.as_tensor(datamodule.stats.std))
        stores = getattr(datamodule, "stores", None)
        if stores:
            self.model.trained_on = dataset_id(list(stores))

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        trained_on = self.model.trained_on
        checkpoint["evaluator_dataset"] = None if trained_on is None else trained_on.to_json()

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        saved = checkpoint.get("hyper_parameters", {})
        keys = ("text_backend", "latent_dim", "ff_dim", "num_layers", "num_heads", "unit_embeddings")
        diffs = [
            f"{k}={saved[k]!r} (this recipe: {self.hparams.get(k)!r})"
            for k in keys
            if k in saved and saved[k] != self.hparams.get(k)
        ]
        if diffs:
            raise ConfigError("checkpoint holds an evaluator of another size: " + ", ".join(diffs))
        if checkpoint.get("evaluator_dataset"):
            self.model.trained_on = DatasetId.from_json(checkpoint["evaluator_dataset"])
        self._from_checkpoint = True

    # -- steps --------------------------------------------------------------------------------
    def _losses(self, batch: dict[str, Any], *, sample: bool) -> dict[str, Tensor] | None:
        captions = list(batch["caption"])
        keep = [bool(c and c.strip()) for c in captions]
        if not any(keep):
            return None
        index = torch.tensor([i for i, k in enumerate(keep) if k], device=batch["motion"].device)
        return retrieval_losses(
            self.model,
            batch["motion"].index_select(0, index),
            batch["frame_mask"].index_select(0, index),
            batch["present"].index_select(0, index),
            [c for c, k in zip(captions, keep, strict=True) if k],
            weights=self.weights,
            temperature=self.hparams.temperature,
            threshold_selfsim=self.hparams.threshold_selfsim,
            sample=sample,
        )

    def _log_terms(self, out: dict[str, Tensor], prefix: str, **kwargs: Any) -> None:
        b = out["text_latent"].shape[0]
        self.log(f"{prefix}/loss", out["loss"], prog_bar=True, batch_size=b, **kwargs)
        for k in ("recons", "kl", "latent", "contrastive"):
            self.log(f"{prefix}/{k}", out[k], batch_size=b, **kwargs)

    def training_step(self, batch: dict[str, Any], batch_idx: int) -> Tensor | None:
        out = self._losses(batch, sample=True)
        if out is None:
            return None
        if not torch.isfinite(out["loss"]):
            raise NonFiniteEvaluatorLoss(
                f"non-finite evaluator loss at global step {self.global_step} (ids {list(batch.get('id', []))[:4]})"
            )
        self._log_terms(out, "train")
        return out["loss"]

    def validation_step(self, batch: dict[str, Any], batch_idx: int) -> None:
        out = self._losses(batch, sample=False)
        if out is None:
            return
        self._log_terms(out, "val", sync_dist=True)
        text = self.model.retrieval_embedding(out["text_latent"])
        motion = self.model.retrieval_embedding(out["motion_latent"])
        self.val_rprecision.update(text, motion)
        self.val_mm_dist.update(text, motion)

    def on_validation_epoch_end(self) -> None:
        if self.val_mm_dist.update_called:
            mm = self.val_mm_dist.compute()  # synchronised across processes
            total, needed = int(mm["num_samples"]), self.val_rprecision.batch_size
            self.log("val/mm_dist", mm["mm_dist"].float())
            if total >= needed:
                scores = self.val_rprecision.compute()
                for k in range(1, self.val_rprecision.top_k + 1):
                    self.log(f"val/top{k}", scores[f"top{k}"].float(), prog_bar=k == 3)
            else:
                warnings.warn(
                    f"validation R-Precision skipped: {total} validation pairs, fewer than one batch of {needed}",
                    UserWarning,
                    stacklevel=2,
                )
                for k in range(1, self.val_rprecision.top_k + 1):  # NaN, so checkpoint monitors find their key
                    self.log(f"val/top{k}", torch.tensor(float("nan")), prog_bar=k == 3)
        self.val_rprecision.reset()
        self.val_mm_dist.reset()

    # -- optimisation -------------------------------------------------------------------------
    def configure_optimizers(self) -> torch.optim.Optimizer:
        params = [p for p in self.parameters() if p.requires_grad]
        return torch.optim.AdamW(params, lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)


class ExportEvaluator(L.Callback):
    """At the end of ``fit``, write the evaluator folder (``config.json`` + ``model.safetensors``).

    ``dirpath`` defaults to ``<trainer.default_root_dir>/evaluator``; it is rewritten at each fit end and its
    checksum is logged.
    """

    def __init__(self, dirpath: str | None = None):
        self.dirpath = dirpath

    def target(self, trainer: L.Trainer) -> Path:
        return Path(self.dirpath) if self.dirpath else Path(trainer.default_root_dir) / "evaluator"

    @rank_zero_only
    def on_fit_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        model = getattr(pl_module, "model", None)
        if not isinstance(model, TextMotionEvaluator):
            return
        extra: dict[str, Any] = {
            "training": {"global_step": int(trainer.global_step), "epoch": int(trainer.current_epoch)}
        }
        datamodule = getattr(trainer, "datamodule", None)
        if datamodule is not None and getattr(datamodule, "data_dirs", None):
            extra["training"]["data"] = [str(d) for d in datamodule.data_dirs]
        folder = save_evaluator(model, self.target(trainer), overwrite=True, extra=extra)
        rank_zero_info(f"wrote {folder}: {model.describe()}")
