"""Body-part encoder and decoder between a frame ``(…, 322)`` and 12 part tokens ``(…, 12, D_b)``.

Each part has its own linear map (its frame values -> D_b, and back). The weights of all parts are
stored packed — one row per (part, frame value) pair, 644 rows for the 12 parts since ``global`` reads
all 322 values — and scattered into one block-sparse dense matrix per call, so the forward pass is a
single GEMM with no loop over parts and no padding parameters. The decoder follows the authors' code:
each frame value is the average of its own part's decoding and the ``global`` token's decoding.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import torch
from torch import Tensor, nn

from motioncraft.motion.layout import FRAME_DIM, PARTS, BodyPart, part


def _packed_index(parts: Sequence[BodyPart]) -> tuple[Tensor, Tensor]:
    """(frame value, part index) of every packed row, parts in token order."""
    dims = [d for p in parts for d in p.dims]
    owner = [i for i, p in enumerate(parts) for _ in p.dims]
    return torch.tensor(dims, dtype=torch.long), torch.tensor(owner, dtype=torch.long)


def _uniform_(tensor: Tensor, bound: Tensor | float) -> None:
    """``nn.Linear``'s default init, U(-b, b) with b = 1/sqrt(fan_in), row-wise when ``bound`` is a tensor."""
    with torch.no_grad():
        tensor.uniform_(-1.0, 1.0).mul_(bound)


class _PackedParts(nn.Module):
    row_dim: Tensor
    row_part: Tensor

    def __init__(self, parts: Sequence[BodyPart]):
        super().__init__()
        self.parts = tuple(parts)
        dims, owner = _packed_index(self.parts)
        self.register_buffer("row_dim", dims, persistent=False)
        self.register_buffer("row_part", owner, persistent=False)

    def part_masks(self, names: Iterable[str]) -> dict[str, Tensor]:
        """Boolean masks, one per parameter, selecting the entries that belong to parts ``names``.

        Used for the paper's "local unfreeze" ablation: multiply gradients by these masks (the packed
        weights of all parts share one tensor, so ``requires_grad`` cannot select parts).
        """
        wanted = torch.tensor([part(n).index for n in names], dtype=torch.long, device=self.row_part.device)
        out = {}
        for name, param in self.named_parameters():
            rows = torch.isin(self._row_owner(name), wanted)
            out[name] = rows.view(-1, *([1] * (param.dim() - 1))).expand_as(param).clone()
        return out

    def _row_owner(self, name: str) -> Tensor:
        """Part index of each entry along the first axis of parameter ``name``."""
        return self.row_part


class PartEncoder(_PackedParts):
    """Frame ``(B, F, 322)`` -> part tokens ``(B, F, 12, D_b)``; part ``i`` sees only ``PARTS[i].dims``."""

    def __init__(self, part_dim: int, parts: Sequence[BodyPart] = PARTS):
        super().__init__(parts)
        self.part_dim = part_dim
        fan_in = torch.tensor([float(p.dim) for p in self.parts])
        self.weight = nn.Parameter(torch.empty(len(self.row_dim), part_dim))
        self.bias = nn.Parameter(torch.empty(len(self.parts), part_dim))
        _uniform_(self.weight, fan_in[self.row_part].rsqrt()[:, None])
        _uniform_(self.bias, fan_in.rsqrt()[:, None])

    def dense_weight(self) -> Tensor:
        """The block-sparse ``(322, 12 * D_b)`` matrix the packed weights stand for."""
        n = len(self.parts)
        dense = self.weight.new_zeros(FRAME_DIM, n, self.part_dim)
        dense = dense.index_put((self.row_dim, self.row_part), self.weight)
        return dense.view(FRAME_DIM, n * self.part_dim)

    def forward(self, x: Tensor) -> Tensor:
        if x.shape[-1] != FRAME_DIM:
            raise ValueError(f"PartEncoder expects (..., {FRAME_DIM}) frames, got {tuple(x.shape)}")
        flat = torch.addmm(self.bias.view(-1), x.reshape(-1, FRAME_DIM), self.dense_weight())
        return flat.view(*x.shape[:-1], len(self.parts), self.part_dim)

    def _row_owner(self, name: str) -> Tensor:
        return torch.arange(len(self.parts), device=self.row_part.device) if name == "bias" else self.row_part


class PartDecoder(_PackedParts):
    """Part tokens ``(B, F, 12, D_b)`` -> frame ``(B, F, 322)``.

    Part ``i`` decodes ``PARTS[i].dims``; a frame value decoded by several parts (its own part and
    ``global``) is their average.
    """

    row_scale: Tensor

    def __init__(self, part_dim: int, parts: Sequence[BodyPart] = PARTS):
        super().__init__(parts)
        self.part_dim = part_dim
        counts = torch.bincount(self.row_dim, minlength=FRAME_DIM)
        if bool((counts == 0).any()):
            raise ValueError("the body parts do not cover every frame value; the decoder would leave gaps")
        self.register_buffer("row_scale", counts.float().reciprocal()[self.row_dim], persistent=False)
        self.weight = nn.Parameter(torch.empty(len(self.row_dim), part_dim))
        self.bias = nn.Parameter(torch.empty(len(self.row_dim)))
        bound = 1.0 / math.sqrt(part_dim)
        _uniform_(self.weight, bound)
        _uniform_(self.bias, bound)

    def dense_weight(self) -> Tensor:
        """The ``(12 * D_b, 322)`` matrix (averaging included) the packed weights stand for."""
        n = len(self.parts)
        dense = self.weight.new_zeros(n, FRAME_DIM, self.part_dim)
        dense = dense.index_put((self.row_part, self.row_dim), self.weight * self.row_scale[:, None])
        return dense.transpose(1, 2).reshape(n * self.part_dim, FRAME_DIM)

    def dense_bias(self) -> Tensor:
        return self.bias.new_zeros(FRAME_DIM).index_add(0, self.row_dim, self.bias * self.row_scale)

    def forward(self, h: Tensor) -> Tensor:
        n = len(self.parts)
        if h.shape[-2:] != (n, self.part_dim):
            raise ValueError(f"PartDecoder expects (..., {n}, {self.part_dim}) part tokens, got {tuple(h.shape)}")
        flat = torch.addmm(self.dense_bias(), h.reshape(-1, n * self.part_dim), self.dense_weight())
        return flat.view(*h.shape[:-2], FRAME_DIM)
