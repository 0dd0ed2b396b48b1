"""Stage 2: train one plug-and-play control branch on a frozen stage-1 model (docs/design.md §5).

``ControlTraining(backbone="runs/t2m-tiny-synth/model", modality="speech")`` loads the stage-1 bundle,
builds a :class:`~motioncraft.models.control_branch.ControlBranch` from the installed plugin's spec and
trains it with the stage-1 loss (x0 prediction, masked MSE) on ``MotionDataModule(modality=...)``
batches. ``unfreeze`` selects what else trains (table :data:`UNFREEZE`; the names follow the paper's
Local-Unfreeze ablation, its table of additional ablations):

* ``"none"`` (default): only the branch. The base model (part encoders/decoders, blocks, text encoder)
  has ``requires_grad=False``, stays in eval mode (no dropout), is never in the optimiser and is left
  out of Lightning checkpoints, so it is bit-identical after training and branches stay hot-swappable.
* ``"local_parts"``: the paper's Local-Unfreeze ✓ row: also the part encoders and decoders of the body
  parts the control drives (``unfreeze_parts``, default the plugin's ``BranchDefaults.local_parts``: hands
  and face for speech, hands for music). The parts' weights are packed in one tensor per layer, so the
  other parts' entries get no gradient and are restored after every optimiser step: they stay
  bit-identical (weight decay included).
* ``"all_parts"``: the paper's Local-Unfreeze ✗ row (the authors' code): every part encoder and decoder.
  This was called ``"local"`` before; that name is refused with the new one.
* ``"full"``: everything stage 1 trained.

With any mode but ``none`` the backbone changes, so :class:`ExportBranch` also writes the tuned model
bundle next to the branch, and the branch records the tuned backbone's id.

``bridge`` picks the branch's zero-initialised output projections (see
:mod:`motioncraft.models.control_branch`): ``"part"`` (default, one ``D_b×D_b`` map shared by the parts)
or ``"latent"`` (the paper's ``D_m×D_m`` on the whole latent).

Conditions are dropped for classifier-free guidance: the control with probability ``cond_dropout``
(a dropped row has no branch residual, exactly what guidance's "off" means), the text according to
``text_guidance_training``: ``"independent"`` (its own dropout ``text_dropout``, default
``cond_dropout``: all four on/off combinations are seen, for compositional or nested guidance),
``"joint"`` (text dropped together with the control: one shared null) or ``"never"`` (no text in stage 2).

The batches are normalised with the stage-2 dataset's statistics; they are mapped into the base
model's space (the statistics it was trained and generates with) before the loss.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, cast

import lightning as L
import numpy as np
import torch
from lightning.pytorch.utilities import rank_zero_only
from torch import Tensor, nn

from motioncraft.checkpoints import load_model, read_bundle_config, save_model, state_fingerprint
from motioncraft.checkpoints.branch import save_branch
from motioncraft.diffusion import GaussianDiffusion, condition_dropout, x0_loss
from motioncraft.diffusion.losses import (
    scale_height_weight,
    snr_weight_cap,
    snr_weights,
    value_weights,
    velocity_loss,
)
from motioncraft.errors import ConfigError
from motioncraft.models.control_branch import BRIDGES, ControlBranch
from motioncraft.models.controlled import ControlledModel
from motioncraft.motion.layout import FRAME_DIM, PART_NAMES
from motioncraft.plugins.registry import Registry
from motioncraft.training.diffusion import DiffusionTraining, batch_captions
from motioncraft.training.text_to_motion import SeededSteps

TextGuidanceTraining = Literal["independent", "joint", "never"]
_PART_CODECS = ("backbone.encoder.", "backbone.decoder.")


@dataclass(frozen=True)
class UnfreezeMode:
    """What trains besides the branch: parameters of the base model under ``prefixes`` (None: every one stage 1
    trained), and with ``per_part`` only the entries of the ``unfreeze_parts`` body parts."""

    prefixes: tuple[str, ...] | None
    per_part: bool = False


#: The stage-2 ``unfreeze`` modes (module docstring), named after the paper's Local-Unfreeze ablation.
UNFREEZE: dict[str, UnfreezeMode] = {
    "none": UnfreezeMode(()),
    "local_parts": UnfreezeMode(_PART_CODECS, per_part=True),
    "all_parts": UnfreezeMode(_PART_CODECS),
    "full": UnfreezeMode(None),
}
#: Former ``unfreeze`` names and what they are called now.
RENAMED_UNFREEZE: dict[str, str] = {"local": "all_parts"}
#: How stage 2 drops the text, from the control's keep mask and a draw of the text's own dropout.
TEXT_KEEP: dict[str, Callable[[Tensor, Callable[[], Tensor]], Tensor]] = {
    "independent": lambda keep_control, draw: draw(),
    "joint": lambda keep_control, draw: keep_control,
    "never": lambda keep_control, draw: torch.zeros_like(keep_control),
}
#: Hyperparameters that must match when resuming from a checkpoint.
_LAYOUT_KEYS = ("modality", "num_blocks", "cond_dim", "unfreeze", "unfreeze_parts", "bridge", "encoder")
_BASE_PREFIX = "model.base."
_BACKBONE_ID_KEY = "motioncraft_backbone_id"


class ControlTraining(SeededSteps, DiffusionTraining):
    """Stage-2 training of one control branch (see the module docstring).

    Args:
        backbone: folder of the stage-1 model bundle (``<run>/model``).
        modality: the condition modality; its plugin must be installed.
        num_blocks, cond_dim: branch size (default: the plugin's :class:`BranchDefaults`).
        unfreeze: ``"none"`` | ``"local_parts"`` | ``"all_parts"`` | ``"full"`` (module docstring).
        unfreeze_parts: with ``local_parts``, the body parts whose encoders/decoders train (default: the
            plugin's ``BranchDefaults.local_parts``).
        bridge: ``"part"`` (default) or ``"latent"``: the branch's output projections.
        encoder: extra constructor options of the plugin's condition encoder (e.g. ``{hidden_dim: 64}``).
        cond_dropout, text_dropout, text_guidance_training: condition dropout for guidance.
        lr, min_lr, weight_decay, warmup_steps: Adam with linear warm-up and cosine decay, as stage 1.
        diffusion_steps, beta_start, beta_end: the noise schedule; default (None): the one the bundle records
            (stage 1's), else 1000 linear steps 1e-4 -> 0.02. A value contradicting the bundle is an error.
        aux_loss_weight: weight of the MoE load-balancing loss of MoE layers that train.
        velocity_loss_weight: weight of the MSE of frame-to-frame differences (MDM's ``L_vel``), as stage 1's
            default: without it a branch adds per-frame motion the x0 MSE barely prices.
        loss_weights, velocity_loss_weights: ``{slice or part name: weight}`` multiplying the named values' terms
            of the x0 MSE and of the velocity loss (default: none), for a control that drives a few of the 322
            values (a root path drives the 3 of ``trans``; benchmarks/RESULTS.md, "Trajectory control branch").
            On a backbone trained with ``root_height_std`` the height's weight in both is multiplied by the scale
            its bundle records (``training.height_loss_scale``), as the backbone's own were.
        snr_weight_max: weigh each row's x0 MSE by its timestep's SNR clamped to ``[1, snr_weight_max]``
            (:func:`~motioncraft.diffusion.losses.snr_weights`; default ``None``: every row 1).
    """

    data_mean: Tensor
    data_std: Tensor
    loss_weights: Tensor | None
    velocity_weights: Tensor | None

    def __init__(
        self,
        backbone: str,
        modality: str,
        num_blocks: int | None = None,
        cond_dim: int | None = None,
        unfreeze: str = "none",  # not a Literal: a former name must reach the check that names its successor
        unfreeze_parts: Sequence[str] | None = None,
        bridge: str = "part",
        encoder: dict[str, Any] | None = None,
        cond_dropout: float = 0.1,
        text_dropout: float | None = None,
        text_guidance_training: TextGuidanceTraining = "independent",
        lr: float = 2e-4,
        min_lr: float = 2e-5,
        weight_decay: float = 0.0,
        warmup_steps: int = 0,
        diffusion_steps: int | None = None,
        beta_start: float | None = None,
        beta_end: float | None = None,
        aux_loss_weight: float = 0.01,
        velocity_loss_weight: float = 1.0,
        loss_weights: dict[str, float] | None = None,
        velocity_loss_weights: dict[str, float] | None = None,
        snr_weight_max: float | None = None,
        *,
        _registry: Registry | None = None,
    ):
        super().__init__()
        snr_weight_cap(snr_weight_max)
        if velocity_loss_weight < 0:
            raise ConfigError(f"velocity_loss_weight must be >= 0, got {velocity_loss_weight}")
        if unfreeze in RENAMED_UNFREEZE:
            raise ConfigError(
                f"unfreeze {unfreeze!r} is now called {RENAMED_UNFREEZE[unfreeze]!r} (every part encoder/decoder, the "
                "paper's Local-Unfreeze ✗ row); the paper's ✓ row (only the parts the control drives) is 'local_parts'"
            )
        if unfreeze not in UNFREEZE:
            raise ConfigError(f"unfreeze must be one of {', '.join(UNFREEZE)}, got {unfreeze!r}")
        if unfreeze_parts is not None and unfreeze != "local_parts":
            raise ConfigError(f"unfreeze_parts applies to unfreeze='local_parts' only, not {unfreeze!r}")
        if bridge not in BRIDGES:
            raise ConfigError(f"bridge must be one of {', '.join(BRIDGES)}, got {bridge!r}")
        if text_guidance_training not in TEXT_KEEP:
            raise ConfigError(
                f"text_guidance_training must be one of {', '.join(TEXT_KEEP)}, got {text_guidance_training!r}"
            )
        for name, p in (("cond_dropout", cond_dropout), ("text_dropout", text_dropout)):
            if p is not None and not 0.0 <= p < 1.0:
                raise ConfigError(f"{name} must be in [0, 1), got {p}")
        if lr <= 0 or min_lr < 0 or min_lr > lr:
            raise ConfigError(f"need 0 <= min_lr <= lr and lr > 0, got lr={lr}, min_lr={min_lr}")
        self.save_hyperparameters(ignore=["_registry"])
        registry = Registry.discover() if _registry is None else _registry
        self.spec = registry.get(modality)  # PluginError naming the package when it is missing
        self.plugin_record = next(r for r in registry.records if r.name == modality and r.ok)
        self.local_parts = self._local_parts(unfreeze, unfreeze_parts)
        base = load_model(backbone)
        self.source_backbone_id = state_fingerprint(base.backbone)
        self._stage1_trainable = {n for n, p in base.named_parameters() if p.requires_grad}
        branch = ControlBranch.for_modality(base.backbone, self.spec, num_blocks, cond_dim, encoder, bridge=bridge)
        self.model = ControlledModel(base, {modality: branch})
        self.schedule = stage1_schedule(backbone, diffusion_steps, beta_start, beta_end)
        self.diffusion = GaussianDiffusion(**self.schedule)
        # the stage-2 dataset's statistics (batches arrive normalised with them); set in setup()
        self.register_buffer("data_mean", torch.zeros(FRAME_DIM), persistent=False)
        self.register_buffer("data_std", torch.ones(FRAME_DIM), persistent=False)
        # a backbone trained with root_height_std records how its height terms were scaled; the branch's are the same
        self.height_loss_scale = stage1_height_loss_scale(backbone)
        for name, weights in (("loss_weights", loss_weights), ("velocity_weights", velocity_loss_weights)):
            self.register_buffer(
                name, scale_height_weight(value_weights(weights), self.height_loss_scale), persistent=False
            )
        self._renormalize = False
        self._feature_stats_installed = False
        self._freeze()
        self.train()

    # -- what trains -------------------------------------------------------------------
    @property
    def branch(self) -> ControlBranch:
        return cast(ControlBranch, self.model.branches[self.hparams.modality])  # add_branch admits no other

    def _local_parts(self, unfreeze: str, given: Sequence[str] | None) -> tuple[str, ...]:
        if unfreeze != "local_parts":
            return ()
        if isinstance(given, str):
            raise ConfigError(f"unfreeze_parts must be a list of body-part names, got {given!r}")
        parts = tuple(self.spec.branch.local_parts if given is None else given)
        unknown = [p for p in parts if p not in PART_NAMES]
        if unknown or not parts:
            what = f"unknown body part(s) {', '.join(map(repr, unknown))}" if unknown else "no body parts"
            source = (
                "unfreeze_parts" if given is not None else f"the {self.spec.name} plugin's BranchDefaults.local_parts"
            )
            raise ConfigError(
                f"unfreeze='local_parts' needs body parts: {source} gives {what}; choose from {', '.join(PART_NAMES)}"
            )
        return parts

    def _freeze(self) -> None:
        mode = UNFREEZE[self.hparams.unfreeze]
        for name, p in self.model.base.named_parameters():
            if mode.prefixes is None:
                p.requires_grad_(name in self._stage1_trainable)
            else:
                p.requires_grad_(name.startswith(mode.prefixes))
        self.branch.requires_grad_(True)
        #: packed part-layer parameters (local_parts) with buffers of their trainable entries and frozen values
        self._part_params: list[tuple[nn.Parameter, str, str]] = []
        if not mode.per_part:
            return
        backbone = self.model.base.backbone
        for layer in (backbone.encoder, backbone.decoder):
            masks = layer.part_masks(self.local_parts)
            for name, p in layer.named_parameters():
                i = len(self._part_params)
                self.register_buffer(f"_part_mask_{i}", masks[name], persistent=False)
                self.register_buffer(f"_part_frozen_{i}", p.detach().clone(), persistent=False)
                p.register_hook(lambda grad, i=i: grad * getattr(self, f"_part_mask_{i}").to(grad.dtype))
                self._part_params.append((p, f"_part_mask_{i}", f"_part_frozen_{i}"))

    def on_train_batch_end(self, outputs: Any, batch: Any, batch_idx: int) -> None:
        # the other parts' entries got no gradient; undo anything the optimiser did to them (weight decay)
        with torch.no_grad():
            for p, mask, frozen in self._part_params:
                p.copy_(torch.where(getattr(self, mask), p, getattr(self, frozen).to(p.dtype)))
        super().on_train_batch_end(outputs, batch, batch_idx)

    def train(self, mode: bool = True) -> ControlTraining:
        """Train mode for what trains; the frozen base stays in eval mode (no dropout)."""
        super().train(mode)
        prefixes = UNFREEZE[self.hparams.unfreeze].prefixes
        if prefixes is not None:
            self.model.base.eval()
            for name, child in self.model.base.named_modules():
                if name and f"{name}.".startswith(prefixes):
                    child.train(mode)
        return self

    # -- data ----------------------------------------------------------------------------
    def setup(self, stage: str) -> None:
        datamodule = getattr(self.trainer, "datamodule", None) if self._trainer is not None else None
        if datamodule is None:
            return
        self._check_window(datamodule)
        stats = getattr(datamodule, "stats", None)
        if stats is not None:
            mean = torch.as_tensor(np.asarray(stats.mean), dtype=torch.float32)
            std = torch.as_tensor(np.asarray(stats.std), dtype=torch.float32)
            base = self.model.base
            self._renormalize = not (torch.equal(mean, base.mean.cpu()) and torch.equal(std, base.std.cpu()))
            self.data_mean.copy_(mean)
            self.data_std.copy_(std)
        if stage == "fit" and not self._feature_stats_installed and getattr(datamodule, "stores", None):
            feature_mean, feature_std = feature_statistics(datamodule.stores, self.hparams.modality)
            self.branch.encoder.set_feature_stats(torch.as_tensor(feature_mean), torch.as_tensor(feature_std))
            self._feature_stats_installed = True

    def _check_window(self, datamodule: Any) -> None:
        config = self.model.base.backbone.config
        window = getattr(datamodule, "window", None)
        if config.positional == "learned" and window is not None and window > config.max_frames:
            raise ConfigError(
                f"data window of {window} frames exceeds the backbone's max_frames={config.max_frames}; "
                "use a smaller data.window"
            )

    def to_model_space(self, motion: Tensor, present: Tensor) -> Tensor:
        """Batch motion normalised with the dataset's statistics -> the base model's values (its representation
        of each window, normalised with the statistics it was trained and generates with)."""
        base = self.model.base
        if not self._renormalize and base.representation.is_identity:
            return motion
        x, _ = base.encode_motion(motion * self.data_std + self.data_mean, present)
        return x

    # -- loss ----------------------------------------------------------------------------
    def _keep_masks(self, b: int, device: torch.device, generator: torch.Generator | None) -> tuple[Tensor, Tensor]:
        hp = self.hparams
        keep_c = torch.ones(b, dtype=torch.bool, device=device)
        if self.training and hp.cond_dropout > 0:
            keep_c = condition_dropout(b, hp.cond_dropout, generator=generator, device=device)
        p = hp.cond_dropout if hp.text_dropout is None else hp.text_dropout

        def draw() -> Tensor:
            if not self.training or p == 0:
                return torch.ones(b, dtype=torch.bool, device=device)
            return condition_dropout(b, p, generator=generator, device=device)

        return keep_c, TEXT_KEEP[hp.text_guidance_training](keep_c, draw)

    def diffusion_loss(self, batch: dict[str, Any], generator: torch.Generator | None = None) -> dict[str, Tensor]:
        modality = self.hparams.modality
        if modality not in batch.get("cond", {}):
            raise ConfigError(
                f"the batches carry no {modality!r} features; use MotionDataModule(modality={modality!r})"
            )
        x0 = self.to_model_space(batch["motion"], batch["present"])
        b = x0.shape[0]
        t = torch.randint(0, self.diffusion.num_steps, (b,), device=x0.device, generator=generator)
        noise = torch.randn(x0.shape, device=x0.device, dtype=x0.dtype, generator=generator)
        x_t = self.diffusion.q_sample(x0, t, noise)
        keep_c, keep_t = self._keep_masks(b, x0.device, generator)
        captions = [c if k else None for c, k in zip(batch_captions(batch), keep_t.tolist(), strict=True)]
        text = self.model.base.encode_text(captions)
        conds = {modality: (batch["cond"][modality], batch["cond_mask"][modality])}
        pred = self.model(
            x_t,
            self.diffusion.model_timesteps(t),
            text,
            batch["frame_mask"],
            conds,
            active={modality: keep_c},
        )
        rows = snr_weights(self.diffusion.alphas_cumprod, t, self.hparams.get("snr_weight_max"))
        mse = x0_loss(pred, x0, batch["present"], batch["frame_mask"], self.loss_weights, rows)
        aux = self.branch.aux_loss
        if self.hparams.unfreeze != "none":
            aux = aux + self.model.base.backbone.aux_loss.to(aux.device)
        out = {"mse": mse, "aux": aux}
        loss = mse + self.hparams.aux_loss_weight * aux
        if self.hparams.velocity_loss_weight > 0:
            out["vel"] = velocity_loss(pred, x0, batch["present"], batch["frame_mask"], self.velocity_weights)
            loss = loss + self.hparams.velocity_loss_weight * out["vel"]
        return {"loss": loss, **out}

    # -- checkpoints -----------------------------------------------------------------------
    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        checkpoint[_BACKBONE_ID_KEY] = self.source_backbone_id
        if self.hparams.unfreeze == "none":  # the frozen base is the bundle on disk: keep checkpoints small
            state = checkpoint["state_dict"]
            for key in [k for k in state if k.startswith(_BASE_PREFIX)]:
                del state[key]

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        saved = dict(checkpoint.get("hyper_parameters", {}))
        if saved.get("unfreeze") in RENAMED_UNFREEZE:
            saved["unfreeze"] = RENAMED_UNFREEZE[saved["unfreeze"]]
        mine = dict(self.hparams)
        diffs = [
            f"{k}={saved[k]!r} (this recipe: {mine.get(k)!r})"
            for k in _LAYOUT_KEYS
            if k in saved and saved[k] != mine.get(k)
        ]
        if diffs:
            raise ConfigError("checkpoint was trained with another branch layout: " + ", ".join(diffs))
        state = checkpoint["state_dict"]
        if not any(k.startswith(_BASE_PREFIX) for k in state):
            saved_id = checkpoint.get(_BACKBONE_ID_KEY)
            if saved_id != self.source_backbone_id:
                raise ConfigError(
                    f"checkpoint was trained on backbone {saved_id}, but {self.hparams.backbone} holds backbone "
                    f"{self.source_backbone_id}"
                )
            state.update({_BASE_PREFIX + k: v for k, v in self.model.base.state_dict().items()})
        self._feature_stats_installed = True  # the checkpoint carries the encoder's feature statistics

    # -- export -----------------------------------------------------------------------------
    def export(
        self, branch_dir: str | Path, model_dir: str | Path | None = None, *, extra: dict[str, Any] | None = None
    ) -> Path:
        """Write the branch (and, when the backbone was tuned, the tuned model bundle to ``model_dir``)."""
        base = self.model.base
        backbone_id = state_fingerprint(base.backbone)
        tuned = backbone_id != self.source_backbone_id
        config: dict[str, Any] = {
            "training": {k: v for k, v in dict(self.hparams).items()},
            "backbone": {
                "path": str(self.hparams.backbone),
                "source_backbone_id": self.source_backbone_id,
                "tuned": tuned,
            },
            **(extra or {}),
        }
        if tuned:
            if model_dir is None:
                raise ConfigError("the backbone was tuned (unfreeze != 'none'): give a folder for the tuned model")
            extra_model = {"stage2": {"modality": self.hparams.modality}, "diffusion": dict(self.schedule)}
            save_model(base, model_dir, extra=extra_model, overwrite=True)
            config["backbone"]["tuned_model"] = str(model_dir)
        record = self.plugin_record
        return save_branch(
            self.branch,
            branch_dir,
            modality=self.hparams.modality,
            plugin_distribution=record.distribution or self.spec.name,
            plugin_version=record.version or self.spec.version,
            backbone_id=backbone_id,
            config=config,
            overwrite=True,
        )


class ExportBranch(L.Callback):
    """At the end of ``fit``, write the branch to ``dirpath`` (default ``<default_root_dir>/branch``).

    When the backbone was tuned (any ``unfreeze`` but none) the tuned model bundle goes to ``model_dirpath``
    (default ``<default_root_dir>/model``); the branch then only fits that model.
    """

    def __init__(self, dirpath: str | None = None, model_dirpath: str | None = None):
        self.dirpath = dirpath
        self.model_dirpath = model_dirpath

    def targets(self, trainer: L.Trainer) -> tuple[Path, Path]:
        root = Path(trainer.default_root_dir)
        return (
            Path(self.dirpath) if self.dirpath else root / "branch",
            Path(self.model_dirpath) if self.model_dirpath else root / "model",
        )

    @rank_zero_only
    def on_fit_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if not isinstance(pl_module, ControlTraining):
            return
        branch_dir, model_dir = self.targets(trainer)
        extra: dict[str, Any] = {"run": {"global_step": int(trainer.global_step), "epoch": int(trainer.current_epoch)}}
        datamodule = getattr(trainer, "datamodule", None)
        if datamodule is not None and getattr(datamodule, "data_dirs", None):
            extra["run"]["data"] = [str(d) for d in datamodule.data_dirs]
        if datamodule is not None and getattr(datamodule, "window", None):
            # the window length the branch saw in training; generation uses it for long-sequence outpainting
            extra["run"]["window"] = int(datamodule.window)
        pl_module.export(branch_dir, model_dir, extra=extra)


#: the schedule stage 1 uses unless its bundle records another (docs/design.md §4)
DEFAULT_SCHEDULE = {"num_steps": 1000, "beta_start": 1e-4, "beta_end": 0.02}


def stage1_schedule(
    backbone: str | Path,
    num_steps: int | None = None,
    beta_start: float | None = None,
    beta_end: float | None = None,
) -> dict[str, Any]:
    """The noise schedule for stage 2: the bundle's recorded one, with explicit values checked against it."""
    folder, config = read_bundle_config(backbone)
    recorded = config.get("diffusion")
    recorded = recorded if isinstance(recorded, dict) else {}
    given = {"num_steps": num_steps, "beta_start": beta_start, "beta_end": beta_end}
    out = {}
    for key, default in DEFAULT_SCHEDULE.items():
        value, saved = given[key], recorded.get(key)
        if value is not None and saved is not None and float(value) != float(saved):
            raise ConfigError(
                f"the backbone was trained with diffusion {key}={saved}, not {value}; leave it unset", path=folder
            )
        out[key] = type(default)(value if value is not None else saved if saved is not None else default)
    return out


def stage1_height_loss_scale(backbone: str | Path) -> float:
    """The factor the backbone's training scaled its root-height loss terms by (``root_height_std``; 1 if none)."""
    folder, config = read_bundle_config(backbone)
    training = config.get("training")
    scale = training.get("height_loss_scale", 1.0) if isinstance(training, dict) else 1.0
    if isinstance(scale, bool) or not isinstance(scale, int | float) or not scale > 0:
        raise ConfigError(f"training.height_loss_scale must be a positive number, got {scale!r}", path=folder)
    return float(scale)


def feature_statistics(stores: Any, modality: str, split: str = "train") -> tuple[np.ndarray, np.ndarray]:
    """Per-channel mean and std (float32) of ``modality``'s features over ``split`` of the given stores."""
    count, mean, m2 = 0, None, None
    for store in stores:
        array = store.feature_array(modality)
        for seq in store.split(split):
            span = seq.features.get(modality)
            if span is None or span.num_frames == 0:
                continue
            chunk = np.asarray(array[span.offset : span.offset + span.num_frames], dtype=np.float64)
            n_b, mean_b = chunk.shape[0], chunk.mean(axis=0)
            m2_b = ((chunk - mean_b) ** 2).sum(axis=0)
            if mean is None:
                count, mean, m2 = n_b, mean_b, m2_b
                continue
            # Chan et al.'s parallel update: exact and stable for any number of sequences
            delta, total = mean_b - mean, count + n_b
            mean = mean + delta * (n_b / total)
            m2 = m2 + m2_b + delta**2 * (count * n_b / total)
            count = total
    if mean is None or m2 is None:
        raise ConfigError(f"no {modality!r} features in the {split} split to compute feature statistics from")
    std = np.sqrt(m2 / count)
    return mean.astype(np.float32), np.maximum(std, 1e-6).astype(np.float32)
