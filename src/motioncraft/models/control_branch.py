"""Plug-and-play control branches (stage 2, docs/design.md §5), in the way of diffusers' ControlNet.

A :class:`ControlBranch` is built from a trained backbone: it deep-copies the backbone's first ``K``
MC-Attn blocks (weights included) and owns the modality's condition encoder. The branch reads the
same part tokens ``H`` the backbone computes from ``x_t`` (``backbone.prepare``; the part encoders are
not copied, so the backbone stays untouched) plus the encoded condition, which enters through a
zero-initialised linear ``cond_dim -> 12 * D_b`` (one projection per body part: speech should drive
hands and head differently from legs, which a single projection broadcast to the parts could only do
through a learned part embedding added regardless of the condition). The output of branch block
``i`` passes a zero-initialised linear, the *bridge* (:data:`BRIDGES`), and becomes the residual added to
the input of backbone block ``i``, multiplied by the branch's ``scale``. At initialisation every residual
is exactly zero, so attaching a branch does not change the backbone's output.

Bridges: ``"part"`` (default) is one ``D_b×D_b`` linear shared by the 12 parts (each part's residual is a
map of that part's own branch token; 4,160 parameters per block at D_b = 64); ``"latent"`` is the paper's
``D_m×D_m`` linear on the whole latent ``D_m = 12·D_b`` (every part's residual may read every part;
590,592 parameters per block at D_b = 64, 142× more). The default stays ``part``: it is what the shipped
recipes and every branch saved so far use (a ``branch.json`` without ``bridge`` loads as ``part``), and
the branch blocks' own graph attention already mixes the parts before the bridge. ``bridge: latent`` in
a stage-2 recipe trains the paper's form.

Alignment of a condition with the motion (the paper's position mask ``M_c``): condition and motion both
start at time 0. Motion frame ``f`` (at ``f / motion_fps`` s) takes the condition frame
``i(f) = floor(f * feature_rate / motion_fps + 1/2)`` and ``M_c[f] = 1`` iff ``i(f) < T_c`` and that
frame is valid in the condition's mask. The encoder is asked for exactly ``F`` motion-rate frames;
its output is multiplied by ``M_c``, so motion frames without condition (audio shorter than the motion,
padding) get no condition input at all. A condition longer than the motion is cropped to the motion's
span (after encoding: the encoder may still look a little past the end, as it would inside a longer
recording). A condition whose length differs from ``round(F * feature_rate / motion_fps)`` frames
emits a :class:`ConditionLengthWarning`.

:class:`MultiControlBranch` runs several branches on the same tokens and sums their residuals, each
with its own scale (diffusers' ``MultiControlNetModel``).
"""

from __future__ import annotations

import copy
import math
import warnings
from collections.abc import Callable, Iterable, Mapping
from types import MappingProxyType
from typing import Any, cast

import torch
from torch import Tensor, nn

from motioncraft.errors import ConfigError
from motioncraft.models.backbone import MotionCraftBackbone
from motioncraft.models.mc_attn import TextContext
from motioncraft.models.moe import MixtureOfExperts
from motioncraft.motion.layout import FPS, NUM_PARTS

#: A condition as given to a branch: features ``(B, T, D)`` alone or with their validity mask ``(B, T)``.
Condition = Tensor | tuple[Tensor, Tensor | None]


class ConditionLengthWarning(UserWarning):
    """A condition does not span exactly the motion's frames; it was cropped or masked (see the module doc)."""


def zero_linear(in_dim: int, out_dim: int) -> nn.Linear:
    """``nn.Linear`` with zero weight and bias (ControlNet's "zero convolution")."""
    layer = nn.Linear(in_dim, out_dim)
    nn.init.zeros_(layer.weight)
    nn.init.zeros_(layer.bias)
    return layer


class LatentBridge(nn.Linear):
    """A zero-initialised ``D_m×D_m`` linear on part tokens ``(..., 12, D_b)`` flattened to ``D_m = 12·D_b``."""

    def __init__(self, part_dim: int):
        super().__init__(NUM_PARTS * part_dim, NUM_PARTS * part_dim)
        nn.init.zeros_(self.weight)
        nn.init.zeros_(self.bias)

    def forward(self, x: Tensor) -> Tensor:
        return super().forward(x.flatten(-2)).view_as(x)


#: The branch-to-backbone projections by name, each built from ``D_b`` (module docstring).
BRIDGES: Mapping[str, Callable[[int], nn.Module]] = MappingProxyType(
    {"part": lambda part_dim: zero_linear(part_dim, part_dim), "latent": LatentBridge}
)


def expected_condition_frames(num_frames: int, feature_rate: float, motion_fps: float = FPS) -> int:
    """Condition frames spanning ``num_frames`` motion frames: ``round(F * feature_rate / motion_fps)``, half up."""
    return int(math.floor(num_frames * feature_rate / motion_fps + 0.5))


def condition_position_mask(
    mask: Tensor | None, length: int, num_frames: int, feature_rate: float, motion_fps: float = FPS
) -> Tensor:
    """The position mask ``M_c`` ``(B, F)`` bool of a condition of ``length`` frames (validity ``mask`` (B, T)).

    ``M_c[b, f]`` is True iff the condition frame ``i(f) = floor(f * feature_rate / motion_fps + 1/2)``
    exists (``i(f) < length``) and is valid. ``mask=None`` means every frame is valid (batch size 1).
    """
    device = mask.device if mask is not None else None
    # the frame arithmetic in float64 on the CPU (exact for hours of frames; MPS has no float64)
    f = torch.arange(num_frames, dtype=torch.float64)
    index = torch.floor(f * (feature_rate / motion_fps) + 0.5).long().to(device)
    inside = index < length
    if mask is None:
        return inside.unsqueeze(0)
    if mask.dim() != 2 or mask.shape[1] != length:
        raise ValueError(f"condition mask must be (batch, {length}), got {tuple(mask.shape)}")
    return mask.to(torch.bool)[:, index.clamp(max=length - 1)] & inside


class ControlBranch(nn.Module):
    """A trainable copy of the first ``K`` backbone blocks driven by one condition modality.

    Build it with :meth:`from_backbone` (any encoder) or :meth:`for_modality` (a plugin's
    :class:`~motioncraft.plugins.spec.ModalitySpec`). ``forward`` returns the ``K`` residuals for the
    backbone's ``block_residuals``.

    Attributes: ``modality`` (name used in messages and by :class:`MultiControlBranch`), ``scale`` (default
    multiplier of the residuals), ``bridge`` (a :data:`BRIDGES` name), ``feature_rate`` / ``motion_fps`` (for
    ``M_c``), ``encoder_ref`` and
    ``encoder_args`` (how the encoder was built; branch files record them), ``backbone_id`` (fingerprint of
    the backbone it was trained against, when known).
    """

    def __init__(
        self,
        blocks: Iterable[nn.Module],
        encoder: nn.Module,
        *,
        part_dim: int,
        cond_dim: int,
        feature_rate: float,
        motion_fps: float = FPS,
        scale: float = 1.0,
        modality: str = "condition",
        encoder_ref: str | None = None,
        encoder_args: Mapping[str, Any] | None = None,
        backbone_id: str | None = None,
        bridge: str = "part",
    ):
        super().__init__()
        self.blocks = nn.ModuleList(blocks)
        if not len(self.blocks):
            raise ConfigError("a control branch needs at least one block")
        if bridge not in BRIDGES:
            raise ConfigError(f"bridge must be one of {', '.join(BRIDGES)}, got {bridge!r}")
        if not feature_rate > 0 or not motion_fps > 0:
            raise ConfigError(f"feature_rate and motion_fps must be positive, got {feature_rate} and {motion_fps}")
        self.encoder: Any = encoder  # an nn.Module; plugins' encoders add set_feature_stats(), which stage 2 calls
        self.cond_proj = zero_linear(cond_dim, NUM_PARTS * part_dim)
        self.bridge = bridge
        self.zero_projs = nn.ModuleList(BRIDGES[bridge](part_dim) for _ in self.blocks)
        self.part_dim, self.cond_dim = part_dim, cond_dim
        self.feature_rate, self.motion_fps = float(feature_rate), float(motion_fps)
        self.scale = float(scale)
        self.modality = modality
        self.encoder_ref = encoder_ref or f"{type(encoder).__module__}:{type(encoder).__qualname__}"
        self.encoder_args = None if encoder_args is None else dict(encoder_args)
        self.backbone_id = backbone_id

    # -- construction --------------------------------------------------------------------
    @classmethod
    def from_backbone(
        cls,
        backbone: MotionCraftBackbone,
        encoder: nn.Module,
        num_blocks: int | None = None,
        cond_dim: int | None = None,
        **kwargs: Any,
    ) -> ControlBranch:
        """Copy ``backbone.blocks[:num_blocks]`` (default: half of them, the paper's K = 2 of 4).

        ``cond_dim`` defaults to ``encoder.out_dim``; ``feature_rate`` / ``motion_fps`` (keywords) default
        to the encoder's attributes of those names. Other keywords go to the constructor.
        """
        layers = len(backbone.blocks)
        k = max(1, layers // 2) if num_blocks is None else num_blocks
        if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= layers:
            raise ConfigError(f"num_blocks must be an integer in 1..{layers} (the backbone's layers), got {k!r}")
        out_dim = getattr(encoder, "out_dim", None)
        if cond_dim is None:
            if out_dim is None:
                raise ConfigError(f"cond_dim is needed: {type(encoder).__name__} has no out_dim attribute")
            cond_dim = int(out_dim)
        elif out_dim is not None and int(out_dim) != cond_dim:
            raise ConfigError(f"cond_dim={cond_dim} differs from the encoder's out_dim={out_dim}")
        for name in ("feature_rate", "motion_fps"):
            if kwargs.get(name) is None:
                value = getattr(encoder, name, None)
                if value is None and name == "feature_rate":
                    raise ConfigError(f"feature_rate is needed: {type(encoder).__name__} has no feature_rate attribute")
                kwargs[name] = FPS if value is None else float(value)
        blocks = [copy.deepcopy(backbone.blocks[i]) for i in range(k)]
        branch = cls(blocks, encoder, part_dim=backbone.config.part_dim, cond_dim=cond_dim, **kwargs)
        # the source backbone may be frozen (stage 2): its copies are trained
        return branch.requires_grad_(True).train(backbone.training)

    @classmethod
    def for_modality(
        cls,
        backbone: MotionCraftBackbone,
        spec: Any,
        num_blocks: int | None = None,
        cond_dim: int | None = None,
        encoder_options: Mapping[str, Any] | None = None,
        motion_fps: float = FPS,
        bridge: str = "part",
    ) -> ControlBranch:
        """A new branch for a plugin's :class:`~motioncraft.plugins.spec.ModalitySpec` (its encoder and defaults).

        The spec's default ``num_blocks`` is capped at the backbone's depth (an explicit value is not).
        """
        k = min(spec.branch.num_blocks, len(backbone.blocks)) if num_blocks is None else num_blocks
        cond_dim = spec.branch.cond_dim if cond_dim is None else cond_dim
        args = {
            "feature_dim": int(spec.feature_dim),
            "out_dim": int(cond_dim),
            "feature_rate": float(spec.feature_rate),
            "motion_fps": float(motion_fps),
            **dict(encoder_options or {}),
        }
        encoder_class = spec.load_encoder_class()
        try:
            encoder = encoder_class(**args)
        except TypeError as exc:
            raise ConfigError(f"{spec.encoder_ref} does not accept these encoder options ({exc})") from None
        return cls.from_backbone(
            backbone,
            encoder,
            k,
            cond_dim,
            scale=spec.branch.scale,
            modality=spec.name,
            encoder_ref=spec.encoder_ref,
            encoder_args=args,
            bridge=bridge,
        )

    @property
    def num_blocks(self) -> int:
        return len(self.blocks)

    @property
    def aux_loss(self) -> Tensor:
        """Load-balancing loss of the MoE layers copied into the branch (zero without MoE)."""
        losses = [m.aux_loss for m in self.modules() if isinstance(m, MixtureOfExperts)]
        if not losses:
            return self.cond_proj.weight.new_zeros(())
        return torch.stack([loss.to(self.cond_proj.weight.device) for loss in losses]).sum()

    # -- the condition -------------------------------------------------------------------
    def condition(self, features: Tensor, mask: Tensor | None, num_frames: int) -> tuple[Tensor, Tensor]:
        """Encoded, aligned condition as part tokens ``(B, F, 12, D_b)`` and its position mask ``M_c`` ``(B, F)``."""
        if features.dim() != 3:
            raise ValueError(f"{self.modality} features must be (batch, frames, dims), got {tuple(features.shape)}")
        b, length, _ = features.shape
        if mask is not None:
            mask = mask.to(device=features.device, dtype=torch.bool)
        self._warn_on_length(length, num_frames)
        states = self.encoder(features, mask, num_frames=num_frames)
        if states.shape != (b, num_frames, self.cond_dim):
            raise ValueError(
                f"{self.encoder_ref} returned {tuple(states.shape)}, expected {(b, num_frames, self.cond_dim)}"
            )
        m_c = condition_position_mask(mask, length, num_frames, self.feature_rate, self.motion_fps)
        m_c = m_c.to(states.device).expand(b, num_frames)
        tokens = self.cond_proj(states.to(self.cond_proj.weight.dtype)).view(b, num_frames, NUM_PARTS, self.part_dim)
        return tokens * m_c[..., None, None].to(tokens.dtype), m_c

    def _warn_on_length(self, length: int, num_frames: int) -> None:
        expected = expected_condition_frames(num_frames, self.feature_rate, self.motion_fps)
        if length == expected:
            return
        span = f"{length} frames at {self.feature_rate:g} Hz ({length / self.feature_rate:.2f} s)"
        motion = f"{num_frames} motion frames ({num_frames / self.motion_fps:.2f} s, {expected} condition frames)"
        if length < expected:
            covered = int((condition_position_mask(None, length, num_frames, self.feature_rate, self.motion_fps)).sum())
            what = f"the last {num_frames - covered} motion frames get no {self.modality} control (M_c = 0)"
        else:
            what = "it is cropped to the motion's span"
        warnings.warn(
            f"{self.modality} condition has {span} for {motion}: {what}", ConditionLengthWarning, stacklevel=3
        )

    # -- the branch ----------------------------------------------------------------------
    def forward(
        self,
        h: Tensor,
        t_emb: Tensor,
        features: Tensor,
        mask: Tensor | None = None,
        *,
        context: TextContext | None = None,
        frame_mask: Tensor | None = None,
        scale: float | None = None,
        active: Tensor | None = None,
    ) -> list[Tensor]:
        """Residuals ``[(B, F, 12, D_b)] * K`` for the backbone's first ``K`` block inputs.

        ``h``, ``t_emb``, ``context``: the backbone's ``prepare(x_t, t, text, text_mask)``. ``scale``
        overrides :attr:`scale`. ``active`` ``(B,)`` bool: rows where False get zero residuals (the branch
        runs on the active rows only).
        """
        s = self.scale if scale is None else float(scale)
        if active is not None:
            active = active.to(device=h.device, dtype=torch.bool).reshape(-1)
            if active.shape != h.shape[:1]:
                raise ValueError(f"active must be ({h.shape[0]},), got {tuple(active.shape)}")
            if not bool(active.all()):
                if not bool(active.any()):
                    return []
                idx = active.nonzero().squeeze(1)
                sub_context = None
                if context is not None:
                    sub_context = TextContext(context.tokens[idx], None if context.mask is None else context.mask[idx])
                sub = self._residuals(
                    h[idx],
                    t_emb[idx],
                    features[idx.to(features.device)],
                    None if mask is None else mask[idx.to(mask.device)],
                    sub_context,
                    None if frame_mask is None else frame_mask[idx],
                    s,
                )
                return [r.new_zeros((h.shape[0], *r.shape[1:])).index_copy(0, idx, r) for r in sub]
        return self._residuals(h, t_emb, features, mask, context, frame_mask, s)

    def _residuals(
        self,
        h: Tensor,
        t_emb: Tensor,
        features: Tensor,
        mask: Tensor | None,
        context: TextContext | None,
        frame_mask: Tensor | None,
        scale: float,
    ) -> list[Tensor]:
        cond, _ = self.condition(features, mask, h.shape[1])
        x = h + cond.to(h.dtype)
        out = []
        for block, zero in zip(self.blocks, self.zero_projs, strict=True):
            x = block(x, t_emb, context, frame_mask)
            out.append(zero(x) * scale)
        return out


def split_condition(cond: Condition) -> tuple[Tensor, Tensor | None]:
    """``features`` or ``(features, mask)`` -> ``(features, mask)``."""
    if isinstance(cond, Tensor):
        return cond, None
    if isinstance(cond, tuple | list) and len(cond) == 2:
        return cond[0], cond[1]
    raise TypeError(f"a condition is a features tensor or a (features, mask) pair, got {type(cond).__name__}")


class MultiControlBranch(nn.Module):
    """Several branches on the same backbone; their residuals are summed (diffusers' multi-ControlNet).

    Branches whose condition is absent from ``conds`` or whose scale is 0 are skipped entirely, so a
    scale of 0 reproduces the other branches alone exactly.
    """

    def __init__(self, branches: Mapping[str, ControlBranch] | None = None):
        super().__init__()
        self.branches = nn.ModuleDict(dict(branches or {}))

    def check_names(self, conds: Mapping[str, object], scales: Mapping[str, float] | None = None) -> None:
        """:class:`ConfigError` when a condition or scale names no attached branch."""
        for label, names in (("conditions", conds), ("scales", scales or {})):
            unknown = sorted(set(names) - set(self.branches))
            if unknown:
                attached = ", ".join(self.branches) or "none"
                raise ConfigError(f"{label} for {', '.join(unknown)} but no such control branch (attached: {attached})")

    def forward(
        self,
        h: Tensor,
        t_emb: Tensor,
        conds: Mapping[str, Condition],
        *,
        scales: Mapping[str, float] | None = None,
        active: Mapping[str, Tensor] | None = None,
        context: TextContext | None = None,
        frame_mask: Tensor | None = None,
    ) -> list[Tensor | None]:
        """Summed residuals (as long as the deepest active branch; ``[]`` when none contributes)."""
        scales = dict(scales or {})
        active = dict(active or {})
        self.check_names(conds, scales)
        total: list[Tensor | None] = []
        for name, branch in cast(Mapping[str, ControlBranch], self.branches).items():
            if name not in conds:
                continue
            s = float(scales.get(name, branch.scale))
            if s == 0.0:
                continue
            features, mask = split_condition(conds[name])
            residuals = branch(
                h, t_emb, features, mask, context=context, frame_mask=frame_mask, scale=s, active=active.get(name)
            )
            total.extend([None] * (len(residuals) - len(total)))
            for i, r in enumerate(residuals):
                total[i] = r if total[i] is None else total[i] + r
        return total
