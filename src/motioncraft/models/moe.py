"""Token-level top-k mixture of experts with a load-balancing auxiliary loss.

Every part token is routed on its own: a linear router gives softmax probabilities over the experts,
the top-k experts process the token and their outputs are summed with the renormalised top-k
probabilities (dropless: no capacity limit, so padded tokens can never push real ones out). Tokens
are sorted by expert and each expert runs one GEMM pair on its contiguous slice.

The auxiliary loss is the Switch-Transformer balance loss ``E · Σ_e f_e · P_e`` over the real
(unpadded) tokens, with ``f_e`` the share of the k·T assignments sent to expert ``e`` and ``P_e``
its mean router probability; it is 1 for perfectly uniform routing. After each forward pass it is
available as ``module.aux_loss``, computed when read (sampling never reads it, so it costs nothing there).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn


class MixtureOfExperts(nn.Module):
    """``(..., D) -> (..., D)``: each token is processed by its top-k of ``num_experts`` GELU MLPs."""

    def __init__(self, dim: int, hidden: int, num_experts: int, top_k: int, dropout: float = 0.0):
        super().__init__()
        if not 1 <= top_k <= num_experts:
            raise ValueError(f"top_k must be in 1..{num_experts}, got {top_k}")
        self.num_experts, self.top_k = num_experts, top_k
        self.router = nn.Linear(dim, num_experts, bias=False)
        self.w1 = nn.Parameter(torch.empty(num_experts, dim, hidden))
        self.b1 = nn.Parameter(torch.empty(num_experts, hidden))
        self.w2 = nn.Parameter(torch.empty(num_experts, hidden, dim))
        self.b2 = nn.Parameter(torch.empty(num_experts, dim))
        for w, b, fan_in in ((self.w1, self.b1, dim), (self.w2, self.b2, hidden)):
            bound = fan_in**-0.5
            nn.init.uniform_(w, -bound, bound)
            nn.init.uniform_(b, -bound, bound)
        self.dropout = nn.Dropout(dropout)
        #: the last forward pass's routing (router probabilities, chosen experts, real-token weights)
        self.routing: tuple[Tensor, Tensor, Tensor] | None = None

    def __getstate__(self) -> dict:
        # the last routing holds non-leaf tensors that deepcopy/pickle refuse: copies start without it
        state = dict(super().__getstate__())
        state["routing"] = None
        return state

    @property
    def aux_loss(self) -> Tensor:
        """The load-balancing loss of the last forward pass (zero before any)."""
        if self.routing is None:
            return torch.zeros(())
        return self._balance_loss(*self.routing)

    def route(self, x: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """Router probabilities ``(T, E)``, chosen experts ``(T, k)`` and their mixing weights ``(T, k)``."""
        probs = self.router(x).float().softmax(dim=-1)
        top_p, top_i = probs.topk(self.top_k, dim=-1)
        return probs, top_i, (top_p / top_p.sum(dim=-1, keepdim=True)).to(x.dtype)

    def forward(self, x: Tensor, mask: Tensor | None = None) -> Tensor:
        """``mask`` (broadcastable to ``x.shape[:-1]``, True = real token) only affects the auxiliary loss."""
        shape = x.shape
        flat = x.reshape(-1, shape[-1])
        probs, experts, weights = self.route(flat)
        k = self.top_k
        assignment = experts.reshape(-1)
        order = assignment.argsort(stable=True)
        token = order.div(k, rounding_mode="floor")
        counts = torch.bincount(assignment, minlength=self.num_experts)
        routed = flat.index_select(0, token)
        outputs = []
        for e, chunk in enumerate(routed.split(counts.tolist())):
            if chunk.shape[0]:
                hidden = self.dropout(F.gelu(torch.addmm(self.b1[e], chunk, self.w1[e])))
                outputs.append(torch.addmm(self.b2[e], hidden, self.w2[e]))
        mixed = torch.cat(outputs) * weights.reshape(-1, 1).index_select(0, order)
        out = flat.new_zeros(flat.shape).index_add_(0, token, mixed)
        self.routing = (probs, experts, self._valid_tokens(probs, mask, shape[:-1]))
        return out.view(shape)

    @staticmethod
    def merge_routing(routings: list[tuple[Tensor, Tensor, Tensor]]) -> tuple[Tensor, Tensor, Tensor]:
        """One routing for several forward passes over parts of a batch (their tokens concatenated)."""
        return (
            torch.cat([r[0] for r in routings]),
            torch.cat([r[1] for r in routings]),
            torch.cat([r[2] for r in routings]),
        )

    @staticmethod
    def _valid_tokens(probs: Tensor, mask: Tensor | None, token_shape: torch.Size) -> Tensor:
        if mask is None:
            return probs.new_ones(probs.shape[0])
        m = mask
        while m.dim() < len(token_shape):
            m = m.unsqueeze(-1)
        return m.expand(token_shape).reshape(-1).to(probs.dtype)

    def _balance_loss(self, probs: Tensor, experts: Tensor, valid: Tensor) -> Tensor:
        total = valid.sum().clamp_min(1.0)
        chosen = F.one_hot(experts, self.num_experts).to(probs.dtype).sum(dim=1)  # (T, E)
        share = (chosen * valid[:, None]).sum(0) / (total * self.top_k)
        mean_prob = (probs * valid[:, None]).sum(0) / total
        return self.num_experts * (share * mean_prob).sum()
