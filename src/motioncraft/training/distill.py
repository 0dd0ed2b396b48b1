"""Consistency distillation of a stage-1 backbone into a few-step one (LCM, Luo et al. 2023; MotionLCM).

``ConsistencyDistillation(teacher="runs/t2m/model")`` trains a student, initialised as a copy of the
teacher, to be a *consistency function* of the teacher's guided probability-flow ODE on the DDIM-50 grid
(:func:`~motioncraft.diffusion.consistency.consistency_grid`). One step, for a batch of training motion ``x_0``:

1. draw a grid index ``n ≥ 1``, ``t = grid[n]``, ``s = grid[n - 1]`` and ``x_t = q_sample(x_0, t)``;
2. the teacher's guided prediction at ``t`` — ``x̂_∅ + w(t)(x̂_c − x̂_∅)`` with the text schedule generation
   uses (``text_guidance``; captionless rows: ``x̂_∅``) — and one DDIM step of it to ``x̂_s``;
3. the target is the EMA student's ``f(x̂_s, s)`` (at ``s = 0``, the grid's boundary, the teacher's prediction
   itself), and the loss is the masked x0 MSE between the student's ``f(x_t, t)`` and it, plus
   ``velocity_loss_weight`` times the MSE of their frame-to-frame differences.

The backbone outputs ``x_0`` already, so ``f`` is the network itself (LCM's ``c_skip`` is ≈ 0 at every grid
point above 0). Guidance is distilled into the student: it runs one pass per step instead of two, and its
bundle records ``distilled`` (sampler ``consistency``, ``steps``), which generation reads as the model's
defaults, with the text weight defaulting to 1 (no null pass).

Control branches trained on the teacher **re-attach** to the student unchanged: the bundle lists the teacher's
backbone id among ``compatible_backbone_ids`` and :func:`~motioncraft.checkpoints.branch.load_branch` accepts
it (measured in benchmarks/RESULTS.md, "Distilled backbone"). A branch may also be trained on the student
like on any backbone.

The teacher is frozen, in eval mode, and left out of Lightning checkpoints (it is the bundle on disk); the
EMA student is kept in them so a resumed run continues exactly.
"""

from __future__ import annotations

import copy
from typing import Any

import torch
from torch import Tensor

from motioncraft.checkpoints import load_model, read_bundle_config, state_fingerprint
from motioncraft.diffusion import GaussianDiffusion, condition_dropout, x0_loss
from motioncraft.diffusion.consistency import CONSISTENCY_GRID, consistency_grid
from motioncraft.diffusion.guidance import motioncraft_guidance_schedule
from motioncraft.diffusion.losses import scale_height_weight, velocity_loss
from motioncraft.errors import ConfigError
from motioncraft.motion.layout import FRAME_DIM
from motioncraft.training.control import stage1_height_loss_scale, stage1_schedule
from motioncraft.training.diffusion import DiffusionTraining, batch_captions
from motioncraft.training.text_to_motion import SeededSteps

_TEACHER_PREFIX = "teacher."
_TEACHER_ID_KEY = "motioncraft_teacher_backbone_id"


class ConsistencyDistillation(SeededSteps, DiffusionTraining):
    """Distil the stage-1 bundle ``teacher`` into a ``steps``-step consistency model (module docstring).

    Args:
        teacher: folder of the stage-1 model bundle (``<run>/model``).
        steps: the sampling steps the student is meant for and records as its default (1 to the grid's 50).
        text_guidance: the text weight distilled in; ``None`` (default): generation's ``1 + 6.5·t/T`` schedule.
        ema_decay: decay of the EMA student that gives the targets (LCM: 0.95).
        cond_dropout: share of rows trained without their caption (the student's unconditional prediction
            follows the teacher's, so speech- or music-only generation keeps a null text).
        aux_loss_weight: weight of the MoE load-balancing loss, as stage 1 (it only reaches the routers).
        velocity_loss_weight: weight of the MSE of frame-to-frame differences between the student's prediction and
            its target (stage 1's ``L_vel``); off by default: at weight 1 it left the student's jitter and FID
            where they were (benchmarks/RESULTS.md, "Distilled backbone").
        lr, min_lr, weight_decay, warmup_steps: Adam with linear warm-up and cosine decay, as stage 1.
        fresh_noise, ends_at_zero: the consistency sampler's options the student records
            (:class:`~motioncraft.diffusion.consistency.ConsistencySampler`; they do not change training). The
            defaults, Song et al.'s fresh noise with the last step at t = 0, measured a third of the jitter of
            the grid's own last point (benchmarks/RESULTS.md, "Distilled backbone").
    """

    data_mean: Tensor
    data_std: Tensor
    loss_weights: Tensor | None
    grid: Tensor

    def __init__(
        self,
        teacher: str,
        steps: int = 4,
        text_guidance: float | None = None,
        ema_decay: float = 0.95,
        cond_dropout: float = 0.1,
        aux_loss_weight: float = 0.01,
        velocity_loss_weight: float = 0.0,
        lr: float = 1e-4,
        min_lr: float = 1e-5,
        weight_decay: float = 0.0,
        warmup_steps: int = 0,
        fresh_noise: float = 1.0,
        ends_at_zero: bool = True,
    ):
        super().__init__()
        if not 0.0 <= fresh_noise <= 1.0:
            raise ConfigError(f"fresh_noise must be a fraction in [0, 1], got {fresh_noise!r}")
        if isinstance(steps, bool) or not isinstance(steps, int) or not 1 <= steps <= CONSISTENCY_GRID:
            raise ConfigError(f"steps must be an integer between 1 and {CONSISTENCY_GRID}, got {steps!r}")
        if not 0.0 <= ema_decay < 1.0:
            raise ConfigError(f"ema_decay must be in [0, 1), got {ema_decay}")
        if not 0.0 <= cond_dropout < 1.0:
            raise ConfigError(f"cond_dropout must be in [0, 1), got {cond_dropout}")
        if velocity_loss_weight < 0:
            raise ConfigError(f"velocity_loss_weight must be >= 0, got {velocity_loss_weight}")
        if text_guidance is not None and not text_guidance >= 0:
            raise ConfigError(f"text_guidance must be >= 0 or null (the generation schedule), got {text_guidance}")
        if lr <= 0 or min_lr < 0 or min_lr > lr:
            raise ConfigError(f"need 0 <= min_lr <= lr and lr > 0, got lr={lr}, min_lr={min_lr}")
        self.save_hyperparameters()
        folder, config = read_bundle_config(teacher)
        self.teacher_config = config
        self.teacher = load_model(folder).requires_grad_(False)
        self.teacher_backbone_id = state_fingerprint(self.teacher.backbone)
        self.model = copy.deepcopy(self.teacher)
        for name, p in self.model.named_parameters():
            p.requires_grad_(not name.startswith("text_encoder.backend."))  # what stage 1 trained trains
        self.ema = copy.deepcopy(self.model).requires_grad_(False)
        self.schedule = stage1_schedule(folder)
        self.diffusion = GaussianDiffusion(**self.schedule)
        self.register_buffer("grid", torch.tensor(consistency_grid(self.diffusion.num_steps)), persistent=False)
        self.register_buffer("data_mean", torch.zeros(FRAME_DIM), persistent=False)
        self.register_buffer("data_std", torch.ones(FRAME_DIM), persistent=False)
        # a teacher trained with root_height_std priced its height by this scale; the student's loss does the same
        self.height_loss_scale = stage1_height_loss_scale(folder)
        self.register_buffer("loss_weights", scale_height_weight(None, self.height_loss_scale), persistent=False)
        self.train()

    def train(self, mode: bool = True) -> ConsistencyDistillation:
        """Train mode for the student; the teacher and the EMA student stay in eval mode (no dropout)."""
        super().train(mode)
        self.teacher.eval()
        self.ema.eval()
        return self

    # -- data ----------------------------------------------------------------------------
    def setup(self, stage: str) -> None:
        datamodule = getattr(self.trainer, "datamodule", None) if self._trainer is not None else None
        stats = getattr(datamodule, "stats", None)
        if stats is not None:
            self.data_mean.copy_(torch.as_tensor(stats.mean))
            self.data_std.copy_(torch.as_tensor(stats.std))

    def model_values(self, batch: dict[str, Any]) -> Tensor:
        """The batch's motion as the teacher's (and student's) normalised values."""
        x0, _ = self.teacher.encode_motion(batch["motion"] * self.data_std + self.data_mean, batch["present"])
        return x0

    # -- the consistency target ----------------------------------------------------------
    def text_weight(self, t: Tensor) -> Tensor:
        """The distilled text guidance weight at training timesteps ``t`` ``(B,)``."""
        w = self.hparams.text_guidance
        if w is None:
            return motioncraft_guidance_schedule(self.diffusion.num_steps)(t)
        return torch.full(t.shape, float(w), device=t.device)

    @torch.no_grad()
    def teacher_prediction(self, x_t: Tensor, t: Tensor, captions: list[str | None], frame_mask: Tensor) -> Tensor:
        """The teacher's guided ``x̂_0`` at ``t``: ``x̂_∅ + w(t)(x̂_c − x̂_∅)``, ``x̂_∅`` for captionless rows."""
        b = x_t.shape[0]
        text = self.teacher.encode_text([*captions, *([None] * b)])
        both = self.teacher(x_t.repeat(2, 1, 1), t.repeat(2), text, frame_mask.repeat(2, 1))
        cond, null = both[:b], both[b:]
        has_text = torch.tensor([c is not None for c in captions], device=x_t.device)
        w = torch.where(has_text, self.text_weight(t), torch.zeros((), device=x_t.device))
        guided = null + w.view(-1, 1, 1).to(null.dtype) * (cond - null)
        # values the training data never had stay neutral, as generation pins them
        return guided.masked_fill(~self.teacher.present, 0.0)

    def ddim_step(self, x_t: Tensor, x0: Tensor, t: Tensor, s: Tensor) -> Tensor:
        """One deterministic DDIM step from timesteps ``t`` to ``s`` (``(B,)``) with the prediction ``x0``."""
        d = self.diffusion
        eps = d.predict_noise_from_x0(x_t, t, x0)
        return d.gather("sqrt_alphas_cumprod", s, x0) * x0 + d.gather("sqrt_one_minus_alphas_cumprod", s, x0) * eps

    @torch.no_grad()
    def consistency_target(
        self, x_t: Tensor, n: Tensor, captions: list[str | None], frame_mask: Tensor
    ) -> tuple[Tensor, Tensor]:
        """``(target, t)`` for ``x_t`` at grid indices ``n`` ``(B,)`` (module docstring, steps 2–3)."""
        t, s = self.grid[n], self.grid[n - 1]
        teacher_x0 = self.teacher_prediction(x_t, t, captions, frame_mask)
        x_s = self.ddim_step(x_t, teacher_x0, t, s)
        ema_x0 = self.ema(x_s, s, self.ema.encode_text(captions), frame_mask).masked_fill(~self.ema.present, 0.0)
        boundary = (s == 0).view(-1, 1, 1)
        return torch.where(boundary, teacher_x0, ema_x0), t

    # -- loss ----------------------------------------------------------------------------
    def diffusion_loss(self, batch: dict[str, Any], generator: torch.Generator | None = None) -> dict[str, Tensor]:
        x0 = self.model_values(batch)
        b = x0.shape[0]
        n = torch.randint(1, self.grid.numel(), (b,), device=x0.device, generator=generator)
        noise = torch.randn(x0.shape, device=x0.device, dtype=x0.dtype, generator=generator)
        x_t = self.diffusion.q_sample(x0, self.grid[n], noise)
        captions = batch_captions(batch)
        if self.training and self.hparams.cond_dropout > 0:
            keep = condition_dropout(b, self.hparams.cond_dropout, generator=generator).tolist()
            captions = [c if k else None for c, k in zip(captions, keep, strict=True)]
        frame_mask = batch["frame_mask"]
        target, t = self.consistency_target(x_t, n, captions, frame_mask)
        pred = self.model(x_t, t, self.model.encode_text(captions), frame_mask)
        mse = x0_loss(pred, target, batch["present"], frame_mask, self.loss_weights)
        aux = self.model.backbone.aux_loss
        out = {"loss": mse + self.hparams.aux_loss_weight * aux, "mse": mse, "aux": aux}
        if self.hparams.velocity_loss_weight > 0:
            out["vel"] = velocity_loss(pred, target, batch["present"], frame_mask, self.loss_weights)
            out["loss"] = out["loss"] + self.hparams.velocity_loss_weight * out["vel"]
        return out

    def on_train_batch_end(self, outputs: Any, batch: Any, batch_idx: int) -> None:
        with torch.no_grad():
            decay = float(self.hparams.ema_decay)
            for target, online in zip(self.ema.parameters(), self.model.parameters(), strict=True):
                if online.requires_grad:
                    target.lerp_(online, 1.0 - decay)
        super().on_train_batch_end(outputs, batch, batch_idx)

    # -- export and checkpoints ----------------------------------------------------------
    def bundle_extra(self) -> dict[str, Any]:
        """What the exported student's ``config.json`` adds: the schedule and the ``distilled`` record."""
        teacher_distilled = self.teacher_config.get("distilled")
        inherited = teacher_distilled.get("compatible_backbone_ids", []) if isinstance(teacher_distilled, dict) else []
        w = self.hparams.text_guidance
        return {
            "diffusion": dict(self.schedule),
            "distilled": {
                "method": "consistency",
                "sampler": "consistency",
                "steps": int(self.hparams.steps),
                "fresh_noise": float(self.hparams.fresh_noise),
                "ends_at_zero": bool(self.hparams.ends_at_zero),
                "grid": int(self.grid.numel()),
                "text_guidance": "1 + 6.5 t/T" if w is None else float(w),
                "teacher": {"path": str(self.hparams.teacher), "backbone_id": self.teacher_backbone_id},
                "compatible_backbone_ids": [self.teacher_backbone_id, *inherited],
            },
        }

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        checkpoint[_TEACHER_ID_KEY] = self.teacher_backbone_id
        state = checkpoint["state_dict"]
        for key in [k for k in state if k.startswith(_TEACHER_PREFIX)]:
            del state[key]

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        saved_id = checkpoint.get(_TEACHER_ID_KEY)
        if saved_id != self.teacher_backbone_id:
            raise ConfigError(
                f"checkpoint was distilled from backbone {saved_id}, but {self.hparams.teacher} holds backbone "
                f"{self.teacher_backbone_id}"
            )
        state = checkpoint["state_dict"]
        state.update({_TEACHER_PREFIX + k: v for k, v in self.teacher.state_dict().items()})
