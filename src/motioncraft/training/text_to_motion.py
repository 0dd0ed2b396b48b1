"""Stage 1: text-to-motion pre-training of the backbone as a LightningModule (docs/design.md §3–§4)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch
from torch import Tensor

from motioncraft.data.datamodule import mix_seeds
from motioncraft.diffusion import GaussianDiffusion, condition_dropout, x0_loss
from motioncraft.diffusion.losses import (
    DEFAULT_VELOCITY_LOSS_WEIGHTS,
    acceleration_loss,
    foot_contact_loss,
    scale_height_weight,
    snr_weight_cap,
    snr_weights,
    value_weights,
    velocity_loss,
)
from motioncraft.diffusion.prediction import Prediction, PredictionType
from motioncraft.errors import ConfigError
from motioncraft.models.config import BackboneConfig, SizeName
from motioncraft.models.text_to_motion import TextToMotionModel
from motioncraft.motion.layout import FRAME_DIM
from motioncraft.motion.representation import HEIGHT_DIM, Anchor, MotionRepresentation, RootEncoding
from motioncraft.skeleton.contact import CONTACT_JOINTS, foot_contacts
from motioncraft.skeleton.fk import joint_positions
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


class TextToMotionTraining(SeededSteps, DiffusionTraining):
    """x0-prediction diffusion training of :class:`TextToMotionModel` on text–motion pairs.

    Every constructor argument is a plain value so recipes set them directly. ``size`` picks a named
    backbone (tiny, small, small-deep, medium, large); ``backbone`` overrides single fields of it
    (e.g. ``{static_graph: false}`` for the ablations). Optimiser: Adam with a cosine decay from ``lr``
    to ``min_lr`` over the run (the paper's 2e-4 → 2e-5), after ``warmup_steps`` of linear warm-up.

    What the denoiser models (:mod:`motioncraft.motion.representation`, recorded in the exported model):
    ``canonical_windows`` puts every training window's first frame at the ground-plane origin facing +Z;
    ``root_encoding="velocity"`` models the root's per-frame ground-plane step instead of its position;
    ``zero_mean_steps`` normalises those steps about 0 rather than their mean, so that a normalised 0 stands
    still (:func:`~motioncraft.data.model_stats.representation_stats`).
    Loss: the masked x0 MSE with optional per-value ``loss_weights`` (``{slice or part name: weight}``),
    plus ``velocity_loss_weight`` times the MSE of frame-to-frame differences (MDM's ``L_vel``);
    ``velocity_loss_weights`` (``{slice or part name: weight}``) multiply the named values' terms of it; the
    default (``None``) is :data:`~motioncraft.diffusion.losses.DEFAULT_VELOCITY_LOSS_WEIGHTS` (the root translation
    10x, measured in benchmarks/RESULTS.md), ``{}`` weighs every value 1;
    ``velocity_loss_max_t`` (default 500, measured in benchmarks/RESULTS.md) limits that term to the rows noised
    below that timestep (the others add 0 to it; ``None``: every row);
    ``acceleration_loss_weight`` (default 0) adds the MSE of second frame differences
    (:func:`~motioncraft.diffusion.losses.acceleration_loss`) on the same rows with the same per-value weights: it
    prices jitter far more than slow motion;
    ``snr_weight_max`` (default ``None``: every row weighs 1, the paper's loss) weighs the x0 MSE of a row noised at
    ``t`` by its signal-to-noise ratio ``ᾱ_t / (1 − ᾱ_t)`` clamped to ``[1, snr_weight_max]``: the low-noise rows,
    whose small noise the plain x0 loss barely prices, count up to that much more (the truncated-SNR weighting of
    Salimans & Ho 2022, capped as in Min-SNR, Hang et al. 2023).
    ``root_height_std`` (metres; default ``None``: the measured spread) sets the scale the root height is normalised
    by. The measured spread over a dataset is mostly how heights differ between clips (bodies, sitting, lying),
    10 cm on the synthetic set, while a clip's own height moves by millimetres a frame; a smaller scale gives the
    height a higher signal-to-noise ratio at every diffusion step, so the denoiser's per-frame error in it is
    fewer millimetres (benchmarks/RESULTS.md, "The root height's scale"). The height's loss weights are multiplied by
    ``(root_height_std / measured)²``, so that the loss prices a centimetre of height as before; the exported bundle
    records that factor as ``training.height_loss_scale`` and branches trained on it scale their own by it.
    ``prediction`` (default ``"x0"``, the paper's) is what the backbone outputs (:mod:`motioncraft.diffusion.prediction`):
    ``"v"`` reads its output out as ``x̂_0 = √ᾱ_t x_t − √(1 − ᾱ_t) v̂``, so that at low noise the motion already in
    ``x_t`` passes through; the loss still prices ``x̂_0``. The exported model records it.
    ``foot_contact_loss_weight`` adds MDM's foot-contact term (:func:`~motioncraft.diffusion.losses.foot_contact_loss`:
    the predicted feet's squared speed where the real feet are planted, through forward kinematics of the
    decoded windows on the neutral body).
    ``text_sentence_token`` gives the text encoder the caption's sentence embedding as an extra token
    (:class:`~motioncraft.text.encoder.TextEncoder`).
    ``text_backend_options`` go to the text backend, e.g. ``{name_or_path: /models/clip-vit-base-patch32}`` for
    CLIP weights in a local folder instead of the Hugging Face cache.
    """

    loss_weights: Tensor
    velocity_weights: Tensor | None
    data_mean: Tensor
    data_std: Tensor

    def __init__(
        self,
        size: SizeName = "tiny",
        backbone: dict[str, Any] | None = None,
        text_backend: str = "minilm",
        text_width: int = 256,
        text_layers: int = 2,
        text_heads: int = 4,
        text_ff_dim: int = 1024,
        text_dropout: float = 0.1,
        text_sentence_token: bool = False,
        diffusion_steps: int = 1000,
        beta_start: float = 1e-4,
        beta_end: float = 0.02,
        cond_dropout: float = 0.1,
        lr: float = 2e-4,
        min_lr: float = 2e-5,
        weight_decay: float = 0.0,
        warmup_steps: int = 0,
        aux_loss_weight: float = 0.01,
        canonical_windows: bool = True,
        root_encoding: RootEncoding = "velocity",
        zero_mean_steps: bool = False,
        velocity_loss_weight: float = 1.0,
        velocity_loss_max_t: int | None = 500,
        velocity_loss_weights: dict[str, float] | None = None,
        acceleration_loss_weight: float = 0.0,
        foot_contact_loss_weight: float = 0.0,
        loss_weights: dict[str, float] | None = None,
        snr_weight_max: float | None = None,
        root_height_std: float | None = None,
        prediction: PredictionType = "x0",
        text_backend_options: dict[str, Any] | None = None,
    ):
        super().__init__()
        snr_weight_cap(snr_weight_max)
        if velocity_loss_weight < 0:
            raise ConfigError(f"velocity_loss_weight must be >= 0, got {velocity_loss_weight}")
        if isinstance(acceleration_loss_weight, bool) or not acceleration_loss_weight >= 0:
            raise ConfigError(f"acceleration_loss_weight must be >= 0, got {acceleration_loss_weight!r}")
        if foot_contact_loss_weight < 0:
            raise ConfigError(f"foot_contact_loss_weight must be >= 0, got {foot_contact_loss_weight}")
        if velocity_loss_max_t is not None and not (
            isinstance(velocity_loss_max_t, int) and 1 <= velocity_loss_max_t <= diffusion_steps
        ):
            raise ConfigError(
                f"velocity_loss_max_t must be a timestep in 1..{diffusion_steps} or null, got {velocity_loss_max_t!r}"
            )
        if root_height_std is not None and (
            isinstance(root_height_std, bool) or not isinstance(root_height_std, int | float) or not root_height_std > 0
        ):
            raise ConfigError(f"root_height_std must be a positive number of metres or null, got {root_height_std!r}")
        if not 0.0 <= cond_dropout < 1.0:
            raise ConfigError(f"cond_dropout must be in [0, 1), got {cond_dropout}")
        if lr <= 0 or min_lr < 0 or min_lr > lr:
            raise ConfigError(f"need 0 <= min_lr <= lr and lr > 0, got lr={lr}, min_lr={min_lr}")
        self.save_hyperparameters()
        config = BackboneConfig.named(size, **dict(backbone or {}))
        text = {
            "backend": {"name": text_backend, **dict(text_backend_options or {})},
            "width": text_width,
            "num_layers": text_layers,
            "num_heads": text_heads,
            "dropout": text_dropout,
            "ff_dim": text_ff_dim,
            "sentence_token": text_sentence_token,
        }
        representation = MotionRepresentation(canonical=canonical_windows, root=root_encoding)
        schedule: dict[str, Any] = {"num_steps": diffusion_steps, "beta_start": beta_start, "beta_end": beta_end}
        self.model = TextToMotionModel(config, text, representation, Prediction(prediction, schedule))
        self.diffusion = GaussianDiffusion(**schedule)
        self.zero_mean_steps = bool(zero_mean_steps)
        if velocity_loss_weights is None:
            velocity_loss_weights = dict(DEFAULT_VELOCITY_LOSS_WEIGHTS)
        #: the recipe's weights, before any height scale (root_height_std) multiplies them
        self._recipe_weights = {
            "loss_weights": value_weights(loss_weights),
            "velocity_weights": value_weights(velocity_loss_weights),
        }
        for name, weights in self._recipe_weights.items():
            self.register_buffer(name, weights, persistent=False)
        # the dataset's statistics (batches arrive normalised with them); set in setup()
        self.register_buffer("data_mean", torch.zeros(FRAME_DIM), persistent=False)
        self.register_buffer("data_std", torch.ones(FRAME_DIM), persistent=False)
        self._stats_installed = False
        self.height_loss_scale = 1.0  # set with root_height_std in setup()

    # -- data statistics travel with the model ------------------------------------------
    def setup(self, stage: str) -> None:
        datamodule = getattr(self.trainer, "datamodule", None) if self._trainer is not None else None
        stats = getattr(datamodule, "stats", None)
        if datamodule is None or stats is None:
            return
        self.data_mean.copy_(torch.as_tensor(stats.mean))
        self.data_std.copy_(torch.as_tensor(stats.std))
        if not self._stats_installed and stage == "fit":
            from motioncraft.data.model_stats import representation_stats, with_height_std

            window = int(getattr(datamodule, "max_frames", None) or self.model.backbone.config.max_frames)
            model_stats = representation_stats(
                datamodule.stores,
                self.model.representation,
                stats,
                window=window,
                zero_mean_steps=self.zero_mean_steps,
            )
            height_std = self.hparams.get("root_height_std")
            if height_std is not None:
                self._scale_height_loss((float(height_std) / float(model_stats.std[HEIGHT_DIM])) ** 2)
                model_stats = with_height_std(model_stats, float(height_std))
            self.model.set_statistics(
                torch.as_tensor(model_stats.mean), torch.as_tensor(model_stats.std), torch.as_tensor(stats.count) > 0
            )
            self._stats_installed = True

    def _scale_height_loss(self, scale: float) -> None:
        # a smaller height std makes a centimetre of height more normalised units; the loss terms of the height
        # are scaled back so that they price it as the measured std did, and only the noise's relative size changes
        self.height_loss_scale = scale
        for name, recipe in self._recipe_weights.items():
            weights = scale_height_weight(recipe, scale)
            setattr(self, name, None if weights is None else weights.to(self.data_std.device))

    def model_values(self, batch: dict[str, Any]) -> Tensor:
        """The batch's motion (normalised with the dataset's statistics) as the model's normalised values."""
        motion: Tensor = batch["motion"]
        if (
            self.model.representation.is_identity
            and torch.equal(self.data_mean, self.model.mean)
            and torch.equal(self.data_std, self.model.std)
        ):
            return motion
        x0, _ = self.model.encode_motion(motion * self.data_std + self.data_mean, batch["present"])
        return x0

    # -- loss ---------------------------------------------------------------------------
    def diffusion_loss(self, batch: dict[str, Any], generator: torch.Generator | None = None) -> dict[str, Tensor]:
        x0 = self.model_values(batch)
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
        mse = x0_loss(pred, x0, batch["present"], batch["frame_mask"], self.loss_weights, self._row_weights(t))
        aux = self.model.backbone.aux_loss
        loss = mse + self.hparams.aux_loss_weight * aux
        out = {"mse": mse, "aux": aux}
        if self.hparams.velocity_loss_weight > 0:
            out["vel"] = self._velocity_loss(pred, x0, t, batch)
            loss = loss + self.hparams.velocity_loss_weight * out["vel"]
        if self.hparams.get("acceleration_loss_weight", 0.0) > 0:
            out["acc"] = self._velocity_loss(pred, x0, t, batch, acceleration_loss)
            loss = loss + self.hparams.acceleration_loss_weight * out["acc"]
        if self.hparams.get("foot_contact_loss_weight", 0.0) > 0:
            out["foot"] = self._foot_contact_loss(pred, x0, batch["frame_mask"])
            loss = loss + self.hparams.foot_contact_loss_weight * out["foot"]
        return {"loss": loss, **out}

    def _row_weights(self, t: Tensor) -> Tensor | None:
        return snr_weights(self.diffusion.alphas_cumprod, t, self.hparams.get("snr_weight_max"))

    def _foot_contact_loss(self, pred: Tensor, x0: Tensor, frame_mask: Tensor) -> Tensor:
        # both windows decoded in the same frame (the window's own), so their foot speeds compare
        anchor = Anchor.identity(x0.shape[0], device=x0.device, dtype=x0.dtype)
        with torch.no_grad():
            real = foot_contacts(joint_positions(self.model.decode_motion(x0, anchor), betas_from_motion=False))
        feet = joint_positions(self.model.decode_motion(pred, anchor), betas_from_motion=False)
        return foot_contact_loss(feet[..., list(CONTACT_JOINTS), :], real, frame_mask)

    def _velocity_loss(
        self, pred: Tensor, x0: Tensor, t: Tensor, batch: dict[str, Any], loss: Callable[..., Tensor] = velocity_loss
    ) -> Tensor:
        """``loss`` (a frame-difference loss) on the rows below ``velocity_loss_max_t``, with the velocity weights."""
        max_t = self.hparams.get("velocity_loss_max_t")
        weights = self.velocity_weights
        if max_t is None:
            return loss(pred, x0, batch["present"], batch["frame_mask"], weights)
        rows = t < max_t
        # the mean over the gated rows, times their share: a row above max_t adds 0, one below what it adds ungated
        gated = loss(pred, x0, batch["present"], batch["frame_mask"] & rows[:, None], weights)
        return gated * rows.to(pred.dtype).mean()

    # -- checkpoints --------------------------------------------------------------------
    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        saved = checkpoint.get("hyper_parameters", {})
        mine = dict(self.hparams)
        diffs = [
            f"{k}={saved[k]!r} (this recipe: {mine.get(k)!r})"
            for k in (
                "size",
                "backbone",
                "text_backend",
                "text_width",
                "text_layers",
                "text_heads",
                "text_ff_dim",
                "text_sentence_token",
                "canonical_windows",
                "root_encoding",
            )
            if k in saved and saved[k] != mine.get(k)
        ]
        if diffs:
            raise ConfigError("checkpoint was trained with another model size or layout: " + ", ".join(diffs))
        self._stats_installed = True  # the checkpoint carries the statistics it was trained with
        if "height_loss_scale" in checkpoint:
            self._scale_height_loss(float(checkpoint["height_loss_scale"]))

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        if self.height_loss_scale != 1.0:
            checkpoint["height_loss_scale"] = self.height_loss_scale
