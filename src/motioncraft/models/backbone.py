"""The MotionCraft denoiser: part encoders -> MC-Attn blocks -> (MoE) -> part decoders, predicting x_0.

Control branches (stage 2) reuse the pieces: ``prepare`` gives the part tokens, the timestep embedding and
the shared text context, ``blocks`` can be deep-copied, and ``forward`` accepts one
residual per block that is added to that block's input (docs/design.md §5).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, TextIO

import torch
from torch import Tensor, nn

from motioncraft.models.config import PAPER_PARAMETERS, SIZES, BackboneConfig, clip_text_stack_parameters
from motioncraft.models.mc_attn import MCAttnBlock, TextContext
from motioncraft.models.moe import MixtureOfExperts
from motioncraft.models.parts import PartDecoder, PartEncoder
from motioncraft.models.timestep import TimestepEmbedder, sinusoidal_embedding
from motioncraft.motion.layout import FRAME_DIM, NUM_PARTS


class MotionCraftBackbone(nn.Module):
    """Whole-body motion diffusion transformer on 12 body-part tokens (the stage-1 text-to-motion model)."""

    #: Most batch rows one CPU forward pass without gradients runs at once; a larger batch is split into
    #: calls of this many rows (same result: rows are independent). A 64-row guided batch of 196 frames
    #: spills the caches and costs 1.8x more per row than 8-row calls (benchmarks/RESULTS.md, "Batching").
    #: None = never split. Gradient passes and accelerators are never split.
    inference_rows: int | None = 8

    def __init__(self, config: BackboneConfig | None = None):
        super().__init__()
        self.config = c = config or BackboneConfig()
        d = c.part_dim
        self.encoder = PartEncoder(d)
        self.part_embedding = nn.Parameter(torch.randn(NUM_PARTS, d) * 0.02)
        table = sinusoidal_embedding(torch.arange(c.max_frames), d)
        if c.positional == "learned":
            self.frame_embedding: nn.Parameter | None = nn.Parameter(table)
        else:
            self.frame_embedding = None
        self.time_embed = TimestepEmbedder(c.time_embed_dim, c.time_embed_dim)
        self.text_norm = nn.LayerNorm(c.text_dim) if c.temporal_text else None
        self.blocks = nn.ModuleList(MCAttnBlock(c) for _ in range(c.num_layers))
        if c.moe_placement == "last":
            self.moe_norm: nn.LayerNorm | None = nn.LayerNorm(d)
            self.moe: MixtureOfExperts | None = MixtureOfExperts(d, c.expert_dim, c.num_experts, c.top_k, c.dropout)
        else:
            self.moe_norm, self.moe = None, None
        self.final_norm = nn.LayerNorm(d)
        self.decoder = PartDecoder(d)
        # built last, so the other modules draw the same initial weights with and without it; no bias: a
        # caption-less row (classifier-free guidance's unconditional pass) adds exactly zero
        self.text_to_time = nn.Linear(c.text_dim, c.time_embed_dim, bias=False) if c.text_in_time else None
        if self.text_to_time is not None:  # zero-initialised: training starts from the paper's model
            nn.init.zeros_(self.text_to_time.weight)

    # -- pieces a control branch reuses ---------------------------------------------------
    def embed(self, x_t: Tensor, t: Tensor | float) -> tuple[Tensor, Tensor]:
        """Noisy frames ``(B, F, 322)`` and steps ``t`` ``(B,)`` -> part tokens ``(B, F, 12, D_b)``, ``t_emb``."""
        if x_t.dim() != 3 or x_t.shape[-1] != FRAME_DIM:
            raise ValueError(f"x_t must be (batch, frames, {FRAME_DIM}), got {tuple(x_t.shape)}")
        b, f, _ = x_t.shape
        h = self.encoder(x_t) + self.part_embedding
        h = h + self._frame_table(f, x_t)[:, None, :]
        t = torch.as_tensor(t, device=x_t.device)
        if t.dim() == 0:
            t = t.expand(b)
        if t.shape != (b,):
            raise ValueError(f"t must be a scalar or have shape ({b},), got {tuple(t.shape)}")
        return h, self.time_embed(t)

    def project_text(self, text: Tensor | None, text_mask: Tensor | None = None) -> TextContext | None:
        """Text token states ``(B, L, text_dim)`` (mask ``(B, L)``, True = real) -> the blocks' shared context.

        The tokens are layer-normalised once per forward pass; each block projects them to its own
        keys/values. Trailing token columns that are padding in every batch row are dropped first
        (exactly the same result, fewer keys: CLIP pads captions to 77 tokens). Returns None when the
        model has no text path, no text is given, or every token is padding (unconditional batch).
        """
        if self.text_norm is None or text is None:
            return None
        if text.dim() != 3 or text.shape[-1] != self.config.text_dim:
            raise ValueError(f"text must be (batch, tokens, {self.config.text_dim}), got {tuple(text.shape)}")
        if text_mask is not None:
            if text_mask.shape != text.shape[:2]:
                raise ValueError(f"text_mask must be {tuple(text.shape[:2])}, got {tuple(text_mask.shape)}")
            text_mask = text_mask.to(device=text.device, dtype=torch.bool)
            if not torch.compiler.is_compiling():  # data-dependent shapes would recompile
                used = text_mask.any(dim=0).nonzero()
                if used.numel() == 0:
                    return None
                length = int(used.max()) + 1
                text, text_mask = text[:, :length], text_mask[:, :length]
                if bool(text_mask.all()):
                    text_mask = None
        return TextContext(self.text_norm(text), text_mask)

    def condition_time(self, t_emb: Tensor, context: TextContext | None) -> Tensor:
        """The timestep embedding with the pooled caption added (``text_in_time``; else ``t_emb`` unchanged).

        The pooled state is the masked mean of the context's tokens; a row without text pools to zero.
        """
        if self.text_to_time is None or context is None:
            return t_emb
        tokens = context.tokens
        if context.mask is None:
            pooled = tokens.mean(dim=1)
        else:
            weights = context.mask[..., None].to(tokens.dtype)
            pooled = (tokens * weights).sum(dim=1) / weights.sum(dim=1).clamp(min=1.0)
        return t_emb + self.text_to_time(pooled)

    def prepare(
        self, x_t: Tensor, t: Tensor | float, text: Tensor | None = None, text_mask: Tensor | None = None
    ) -> tuple[Tensor, Tensor, TextContext | None]:
        """What the blocks take: part tokens, the (text-conditioned) timestep embedding and the text context."""
        h, t_emb = self.embed(x_t, t)
        context = self.project_text(text, text_mask)
        return h, self.condition_time(t_emb, context), context

    def decode(self, h: Tensor, frame_mask: Tensor | None = None) -> Tensor:
        """Part tokens after the last block -> ``x_0`` prediction ``(B, F, 322)`` (MoE refinement included)."""
        if self.moe is not None and self.moe_norm is not None:
            h = h + self.moe(self.moe_norm(h), frame_mask)
        return self.decoder(self.final_norm(h))

    # -- the denoiser ---------------------------------------------------------------------
    def forward(
        self,
        x_t: Tensor,
        t: Tensor | float,
        text: Tensor | None = None,
        text_mask: Tensor | None = None,
        frame_mask: Tensor | None = None,
        block_residuals: Sequence[Tensor | None] | None = None,
    ) -> Tensor:
        """Predict ``x_0`` ``(B, F, 322)`` from ``x_t`` at steps ``t``.

        ``frame_mask`` ``(B, F)``: True = real frame (padded frames never influence real ones).
        ``block_residuals[i]`` ``(B, F, 12, D_b)`` is added to the input of block ``i`` (ControlNet-style);
        the sequence may be shorter than the number of blocks, and ``None`` entries are skipped.
        """
        rows = self.inference_rows
        if rows and x_t.dim() == 3 and x_t.shape[0] > rows and x_t.device.type == "cpu" and not torch.is_grad_enabled():
            per_row = [text, text_mask, frame_mask, *(block_residuals or ())]
            if isinstance(t, Tensor) and t.dim():
                per_row.append(t)
            # anything of another batch size goes the unsplit way, which names the mismatch
            if all(v is None or v.shape[:1] == x_t.shape[:1] for v in per_row):
                return self._forward_in_chunks(rows, x_t, t, text, text_mask, frame_mask, block_residuals)
        return self._forward(x_t, t, text, text_mask, frame_mask, block_residuals)

    def _forward_in_chunks(
        self,
        rows: int,
        x_t: Tensor,
        t: Tensor | float,
        text: Tensor | None,
        text_mask: Tensor | None,
        frame_mask: Tensor | None,
        block_residuals: Sequence[Tensor | None] | None,
    ) -> Tensor:
        """:meth:`forward` in calls of ``rows`` rows; the MoE routing (for ``aux_loss``) covers the whole batch."""
        t = torch.as_tensor(t, device=x_t.device)
        if t.dim() == 0:
            t = t.expand(x_t.shape[0])
        experts = [m for m in self.modules() if isinstance(m, MixtureOfExperts)]
        routings: list[list[tuple[Tensor, Tensor, Tensor]]] = [[] for _ in experts]
        outputs = []
        for start in range(0, x_t.shape[0], rows):
            part = slice(start, start + rows)
            residuals = None if block_residuals is None else [None if r is None else r[part] for r in block_residuals]
            outputs.append(
                self._forward(
                    x_t[part],
                    t[part],
                    None if text is None else text[part],
                    None if text_mask is None else text_mask[part],
                    None if frame_mask is None else frame_mask[part],
                    residuals,
                )
            )
            for moe, routing in zip(experts, routings, strict=True):
                if moe.routing is not None:
                    routing.append(moe.routing)
        for moe, routing in zip(experts, routings, strict=True):
            moe.routing = MixtureOfExperts.merge_routing(routing) if routing else None
        return torch.cat(outputs)

    def _forward(
        self,
        x_t: Tensor,
        t: Tensor | float,
        text: Tensor | None,
        text_mask: Tensor | None,
        frame_mask: Tensor | None,
        block_residuals: Sequence[Tensor | None] | None,
    ) -> Tensor:
        h, t_emb, context = self.prepare(x_t, t, text, text_mask)
        if frame_mask is not None:
            if frame_mask.shape != x_t.shape[:2]:
                raise ValueError(f"frame_mask must be {tuple(x_t.shape[:2])}, got {tuple(frame_mask.shape)}")
            frame_mask = frame_mask.to(device=x_t.device, dtype=torch.bool)
        residuals = list(block_residuals or ())
        if len(residuals) > len(self.blocks):
            raise ValueError(f"got {len(residuals)} block residuals for {len(self.blocks)} blocks")
        for i, block in enumerate(self.blocks):
            residual = residuals[i] if i < len(residuals) else None
            if residual is not None:
                if residual.shape != h.shape:
                    raise ValueError(f"block_residuals[{i}] must be {tuple(h.shape)}, got {tuple(residual.shape)}")
                h = h + residual
            h = block(h, t_emb, context, frame_mask)
        return self.decode(h, frame_mask)

    @property
    def aux_loss(self) -> Tensor:
        """Sum of the MoE load-balancing losses of the last forward pass (zero without MoE)."""
        losses = [m.aux_loss for m in self.modules() if isinstance(m, MixtureOfExperts)]
        if not losses:
            return self.part_embedding.new_zeros(())
        return torch.stack([loss.to(self.part_embedding.device) for loss in losses]).sum()

    def _frame_table(self, frames: int, like: Tensor) -> Tensor:
        if self.frame_embedding is None:
            return sinusoidal_embedding(torch.arange(frames, device=like.device), self.config.part_dim).to(like.dtype)
        if frames > self.frame_embedding.shape[0]:
            raise ValueError(
                f"{frames} frames exceed max_frames={self.frame_embedding.shape[0]} of this backbone; "
                "generate long motions in windows or use positional='sinusoidal'"
            )
        return self.frame_embedding[:frames]


def count_parameters(model: nn.Module, trainable_only: bool = False) -> int:
    """Number of parameter values of ``model`` (optionally only those with ``requires_grad``)."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad or not trainable_only)


def parameter_table(**overrides: object) -> list[dict[str, Any]]:
    """Our parameter counts for every named size beside the paper's (which include the text stack)."""
    text_stack = clip_text_stack_parameters()
    rows = []
    for size, (layers, dim) in SIZES.items():
        ours = count_parameters(MotionCraftBackbone(BackboneConfig.named(size, **overrides)))
        rows.append(
            {
                "size": size,
                "layers": layers,
                "part_dim": dim,
                "backbone": ours,
                "with_text_stack": ours + text_stack,
                "paper": PAPER_PARAMETERS[size],
            }
        )
    return rows


def print_parameter_table(file: TextIO | None = None, **overrides: object) -> None:
    """Print :func:`parameter_table` (millions of parameters)."""
    print(f"{'size':<11} {'layers':>6} {'D_b':>4} {'backbone':>9} {'+text':>8} {'paper':>7}", file=file)
    for r in parameter_table(**overrides):
        print(
            f"{r['size']:<11} {r['layers']:>6} {r['part_dim']:>4} {r['backbone'] / 1e6:>8.2f}M "
            f"{r['with_text_stack'] / 1e6:>7.1f}M {r['paper'] / 1e6:>6.0f}M",
            file=file,
        )
    print(
        f"(+text = backbone + {clip_text_stack_parameters() / 1e6:.1f}M: CLIP ViT-B/32 text tower, linear, 2 layers)",
        file=file,
    )
