"""A stage-1 model with any set of control branches attached, as one denoiser (docs/design.md §5).

``ControlledModel(base, {"speech": branch, "music": other})`` predicts ``x_0`` from ``x_t``, the text and
the conditions present in ``conds``; each branch's residuals are scaled and summed before they enter the
backbone. The base model is held, not copied: attaching, detaching or rescaling branches never changes it.

For classifier-free guidance, :meth:`ControlledModel.guided` closes over one batch's conditions and
gives a :class:`~motioncraft.diffusion.guidance.ConditionedModel`: the guidance names ``"text"`` and each
branch's modality; a condition off in a row means the text is masked ("no text") or that branch's
residual is dropped, so text, speech and music each get their own guidance weight.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import cast

import torch
from torch import Tensor, nn

from motioncraft.diffusion.guidance import tile_rows
from motioncraft.errors import ConfigError
from motioncraft.models.control_branch import Condition, ControlBranch, MultiControlBranch, split_condition
from motioncraft.models.text_to_motion import TextToMotionModel
from motioncraft.text.encoder import TextCondition

#: The guidance name of the text condition (it cannot name a branch).
TEXT = "text"


class ControlledModel(nn.Module):
    """``model(x_t, t, text, frame_mask, conds, scales, active) -> x0`` for a base model plus control branches."""

    def __init__(self, base: TextToMotionModel, branches: Mapping[str, ControlBranch] | None = None):
        super().__init__()
        self.base = base
        self.control = MultiControlBranch()
        for name, branch in (branches or {}).items():
            self.add_branch(name, branch)

    @property
    def branches(self) -> nn.ModuleDict:
        """The attached branches by modality name."""
        return self.control.branches

    def add_branch(self, name: str, branch: ControlBranch) -> None:
        """Attach ``branch`` under ``name`` (replacing a branch of that name)."""
        if not isinstance(branch, ControlBranch):
            raise ConfigError(f"branch {name!r} must be a ControlBranch, got {type(branch).__name__}")
        if name == TEXT or not name.isidentifier():
            raise ConfigError(f"{name!r} cannot name a control branch (reserved or not an identifier)")
        config = self.base.backbone.config
        if branch.part_dim != config.part_dim or branch.num_blocks > config.num_layers:
            raise ConfigError(
                f"branch {name!r} ({branch.num_blocks} blocks of width {branch.part_dim}) does not fit a backbone "
                f"of {config.num_layers} layers of width {config.part_dim}"
            )
        self.control.branches[name] = branch

    def remove_branch(self, name: str) -> ControlBranch:
        """Detach and return the branch ``name``."""
        if name not in self.control.branches:
            raise ConfigError(f"no control branch {name!r} (attached: {', '.join(self.control.branches) or 'none'})")
        branch = cast(ControlBranch, self.control.branches[name])  # add_branch admits no other
        del self.control.branches[name]
        return branch

    def forward(
        self,
        x_t: Tensor,
        t: Tensor,
        text: TextCondition | None,
        frame_mask: Tensor | None = None,
        conds: Mapping[str, Condition] | None = None,
        scales: Mapping[str, float] | None = None,
        active: Mapping[str, Tensor] | None = None,
    ) -> Tensor:
        """Predict ``x_0`` ``(B, F, 322)``.

        ``conds``: ``{modality: features (B, T, D) or (features, mask (B, T))}``; a branch without an entry is
        off. ``scales`` overrides branch scales. ``active``: ``{"text" or modality: (B,) bool}`` switches a
        condition off per row (text masked, residual dropped); conditions not named stay on.
        """
        active = dict(active or {})
        if text is not None and TEXT in active:
            text = text.where(active.pop(TEXT))
        active.pop(TEXT, None)
        conds = dict(conds or {})
        self.control.check_names(conds, scales)
        residuals: list[Tensor | None] = []
        if conds:
            backbone = self.base.backbone
            h, t_emb, context = backbone.prepare(
                x_t, t, None if text is None else text.tokens, None if text is None else text.mask
            )
            if frame_mask is not None:
                frame_mask = frame_mask.to(device=x_t.device, dtype=torch.bool)
            residuals = self.control(
                h, t_emb, conds, scales=scales, active=active, context=context, frame_mask=frame_mask
            )
        return self.base(x_t, t, text, frame_mask, residuals or None)

    def guided(
        self,
        text: TextCondition | None,
        conds: Mapping[str, Condition] | None = None,
        frame_mask: Tensor | None = None,
        scales: Mapping[str, float] | None = None,
    ) -> ConditionedControl:
        """A :class:`~motioncraft.diffusion.guidance.ConditionedModel` over one batch's conditions."""
        return ConditionedControl(self, text, conds, frame_mask, scales)


class ConditionedControl:
    """``adapter(x_t (N, F, 322), t (N,), active) -> x0`` with the batch's conditions tiled to ``N = K * B`` rows.

    ``active`` may name ``"text"`` and any attached branch; a name it omits stays on.
    """

    def __init__(
        self,
        model: ControlledModel,
        text: TextCondition | None,
        conds: Mapping[str, Condition] | None = None,
        frame_mask: Tensor | None = None,
        scales: Mapping[str, float] | None = None,
    ):
        self.model = model
        self.text = text
        self.conds = {name: split_condition(c) for name, c in (conds or {}).items()}
        self.frame_mask = frame_mask
        self.scales = dict(scales or {})
        unknown = sorted(set(self.conds) - set(model.branches))
        if unknown:
            raise ConfigError(f"conditions for {', '.join(unknown)} but no such control branch is attached")

    def __call__(self, x_t: Tensor, t: Tensor, active: Mapping[str, Tensor]) -> Tensor:
        unknown = sorted(set(active) - {TEXT} - set(self.model.branches))
        if unknown:
            raise ConfigError(f"guidance names {', '.join(unknown)}, which is neither 'text' nor an attached branch")
        rows = x_t.shape[0]
        text = (
            None
            if self.text is None
            else TextCondition(tile_rows(self.text.tokens, rows), tile_rows(self.text.mask, rows))
        )
        conds = {
            name: (tile_rows(f, rows), None if m is None else tile_rows(m, rows)) for name, (f, m) in self.conds.items()
        }
        frame_mask = None if self.frame_mask is None else tile_rows(self.frame_mask, rows)
        return self.model(x_t, t, text, frame_mask, conds, self.scales, active)
