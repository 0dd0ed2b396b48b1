"""The stage-1 model as one module: text encoder + backbone + the normalisation it was trained with.

This is what a trained checkpoint holds and what generation runs. The LightningModule in
``motioncraft.training`` only adds the loss and the optimiser around it.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor, nn

from motioncraft.diffusion.prediction import Prediction
from motioncraft.models.backbone import MotionCraftBackbone
from motioncraft.models.config import BackboneConfig
from motioncraft.motion.layout import FRAME_DIM
from motioncraft.motion.representation import Anchor, MotionRepresentation
from motioncraft.text.encoder import TextCondition, TextEncoder


class TextToMotionModel(nn.Module):
    """``model(x_t, t, text, frame_mask) -> x0`` in the normalised space of its training data.

    ``representation`` says how a raw window becomes the values the backbone models (canonical ground-plane
    frame, root as velocity; :mod:`motioncraft.motion.representation`); ``mean``/``std`` (322,) are the
    training set's statistics of those values. ``prediction`` says what the backbone's output means
    (:mod:`motioncraft.diffusion.prediction`; default the paper's ``x_0``); :meth:`forward` always returns
    ``x̂_0``. :meth:`encode_motion`/:meth:`decode_motion` map between raw SMPL-X windows and the model's
    normalised space; ``normalize``/``denormalize`` are the per-value affine part alone. The statistics are
    buffers, so they travel with the weights.
    """

    mean: Tensor
    std: Tensor
    present: Tensor

    def __init__(
        self,
        backbone: BackboneConfig,
        text: dict[str, Any] | TextEncoder,
        representation: MotionRepresentation | None = None,
        prediction: Prediction | None = None,
    ):
        super().__init__()
        self.representation = representation or MotionRepresentation()
        self.prediction = prediction or Prediction()
        self.text_encoder = text if isinstance(text, TextEncoder) else TextEncoder.from_config(text)
        if backbone.text_dim != self.text_encoder.width:
            backbone = backbone.replace(text_dim=self.text_encoder.width)
        self.backbone = MotionCraftBackbone(backbone)
        self.register_buffer("mean", torch.zeros(FRAME_DIM))
        self.register_buffer("std", torch.ones(FRAME_DIM))
        #: which of the 322 values the training data really had (the others were neutral fill)
        self.register_buffer("present", torch.ones(FRAME_DIM, dtype=torch.bool))

    # -- configuration ---------------------------------------------------------------------
    def config(self) -> dict[str, Any]:
        """Plain data that :meth:`from_config` rebuilds this module from (weights come separately)."""
        config = {"backbone": self.backbone.config.to_dict(), "text": self.text_encoder.config()}
        # bundles from before this field existed read as the identity representation
        if not self.representation.is_identity:
            config["representation"] = self.representation.to_dict()
        if not self.prediction.is_x0:
            config["prediction"] = self.prediction.to_dict()
        return config

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> TextToMotionModel:
        representation = MotionRepresentation.from_dict(config.get("representation"))
        prediction = Prediction.from_dict(config.get("prediction"))
        return cls(BackboneConfig.from_dict(dict(config["backbone"])), dict(config["text"]), representation, prediction)

    def set_statistics(self, mean: Tensor, std: Tensor, present: Tensor | None = None) -> None:
        """Install the training data's per-value mean/std (322,) and which values it had."""
        mean = torch.as_tensor(mean, dtype=torch.float32).reshape(FRAME_DIM)
        std = torch.as_tensor(std, dtype=torch.float32).reshape(FRAME_DIM)
        if not (torch.isfinite(mean).all() and torch.isfinite(std).all() and (std > 0).all()):
            raise ValueError("normalisation statistics must be finite with a positive std")
        self.mean.copy_(mean)
        self.std.copy_(std)
        if present is not None:
            self.present.copy_(torch.as_tensor(present, dtype=torch.bool).reshape(FRAME_DIM))

    def normalize(self, motion: Tensor) -> Tensor:
        return (motion - self.mean) / self.std

    def denormalize(self, x: Tensor) -> Tensor:
        return x * self.std + self.mean

    def encode_motion(
        self, motion: Tensor, present: Tensor | None = None, anchor: Anchor | None = None
    ) -> tuple[Tensor, Anchor]:
        """Raw windows ``(B, F, 322)`` -> the model's normalised values and each window's anchor.

        ``present`` ``(322,)`` or ``(B, 322)`` sets absent values to 0 (the neutral value's normalised
        position); ``anchor`` places the windows in another frame (default: each window's own first frame).
        """
        values, anchor = self.representation.encode(motion, anchor)
        x = self.normalize(values)
        if present is not None:
            mask = present.to(device=x.device, dtype=torch.bool)
            x = torch.where(
                mask.unsqueeze(-2) if mask.dim() == 2 else mask, x, torch.zeros((), dtype=x.dtype, device=x.device)
            )
        return x, anchor

    def decode_motion(self, x: Tensor, anchor: Anchor) -> Tensor:
        """The model's normalised values ``(B, F, 322)`` -> raw SMPL-X windows placed at ``anchor``."""
        return self.representation.decode(self.denormalize(x), anchor)

    # -- the denoiser ----------------------------------------------------------------------
    def encode_text(self, captions: list[str | None]) -> TextCondition:
        """Captions (``None`` = no text) -> token states on this module's device."""
        cond = self.text_encoder(captions)
        return cond.to(self.mean.device)

    def forward(
        self,
        x_t: Tensor,
        t: Tensor,
        text: TextCondition | None,
        frame_mask: Tensor | None = None,
        block_residuals: list[Tensor | None] | None = None,
    ) -> Tensor:
        tokens = None if text is None else text.tokens
        mask = None if text is None else text.mask
        output = self.backbone(x_t, t, tokens, mask, frame_mask, block_residuals)
        return self.prediction(output, x_t, t)
