"""Face L2 (S2G): the error of the generated FLAME expression against the ground truth, where the face is data."""

from __future__ import annotations

import torch
from torch import Tensor
from torchmetrics import Metric

from motioncraft.errors import ConfigError
from motioncraft.motion.layout import FRAME_DIM, SLICES

__all__ = ["FaceL2"]

_EXPRESSION = SLICES["face_expr"]


class FaceL2(Metric):
    """Mean squared error per expression coefficient (``face_expr``, 50 values) over valid frames.

    ``update(generated (B, F, 322), target (B, F, 322), present (B, 322), frame_mask (B, F) | None)`` with raw
    (denormalised) values; ``present`` is the ground truth's mask: only coefficients present in the data
    count, so datasets without faces (HumanML3D, FineDance) contribute nothing instead of a fake 0.
    ``compute() -> {"face_l2", "num_values", "num_sequences"}``.

    The authors' evaluation copied the ground-truth face into the generated motion before scoring
    (docs/design.md §8). With ``check_copied`` (default) a batch whose generated expression equals the target
    bit for bit on every scored value of a sequence is refused with a :class:`ConfigError`: pass the model's
    own output.
    """

    is_differentiable = False
    higher_is_better = False
    full_state_update = False

    total: Tensor
    num_values: Tensor
    num_sequences: Tensor

    def __init__(self, check_copied: bool = True, **kwargs) -> None:
        super().__init__(**kwargs)
        self.check_copied = check_copied
        self.add_state("total", torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("num_values", torch.zeros((), dtype=torch.long), dist_reduce_fx="sum")
        self.add_state("num_sequences", torch.zeros((), dtype=torch.long), dist_reduce_fx="sum")

    def update(self, generated: Tensor, target: Tensor, present: Tensor, frame_mask: Tensor | None = None) -> None:
        if generated.shape != target.shape or generated.dim() != 3 or generated.shape[-1] != FRAME_DIM:
            raise ValueError(
                f"expected generated and target motions (B, F, {FRAME_DIM}), got {tuple(generated.shape)} "
                f"and {tuple(target.shape)}"
            )
        b, f = generated.shape[:2]
        if present.shape != (b, FRAME_DIM):
            raise ValueError(f"present must be ({b}, {FRAME_DIM}), got {tuple(present.shape)}")
        frames = torch.ones(b, f, dtype=torch.bool, device=generated.device) if frame_mask is None else frame_mask
        mask = frames.bool()[:, :, None] & present.bool()[:, None, _EXPRESSION]
        diff = (generated[..., _EXPRESSION].detach().double() - target[..., _EXPRESSION].double()) * mask
        counted = mask.flatten(1).sum(-1)
        scored = counted > 0
        if self.check_copied and scored.any():
            identical = (diff.flatten(1) == 0).all(-1) & scored
            if identical.any():
                raise ConfigError(
                    f"the generated face expression equals the ground truth exactly in {int(identical.sum())} "
                    "sequence(s): it looks copied from the ground truth before scoring; score the model's own output"
                )
        self.total += diff.square().sum()
        self.num_values += counted.sum()
        self.num_sequences += scored.sum()

    def compute(self) -> dict[str, Tensor]:
        if int(self.num_values) == 0:
            raise ValueError("Face L2 is undefined: no sequence had face expression data (present mask)")
        return {
            "face_l2": self.total / self.num_values,
            "num_values": self.num_values.clone(),
            "num_sequences": self.num_sequences.clone(),
        }
