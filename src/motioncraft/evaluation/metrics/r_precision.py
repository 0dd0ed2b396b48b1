"""Text–motion retrieval metrics of the T2M protocol: R-Precision in batches of 32 and MM-Dist (Guo et al. 2022).

Both take matched pairs ``(text embedding, motion embedding)`` from the evaluator
(:meth:`~motioncraft.evaluation.evaluator.TextMotionEvaluator.encode_text` /
:meth:`~motioncraft.evaluation.evaluator.TextMotionEvaluator.encode_motion`), row ``i`` of both being one pair.
"""

from __future__ import annotations

import torch
from torch import Tensor
from torchmetrics import Metric
from torchmetrics.utilities import dim_zero_cat

from motioncraft.errors import ConfigError

__all__ = ["MultimodalDistance", "RPrecision", "retrieval_ranks"]


def retrieval_ranks(text: Tensor, motion: Tensor) -> Tensor:
    """Rank (0 = best) of each text's own motion among the motions of its batch, by Euclidean distance.

    ``text``/``motion`` are ``(..., N, D)``; returns ``(..., N)`` long. Ties count against the match
    (rank = number of OTHER motions at a distance <= the true one), so a degenerate evaluator whose
    embeddings are all equal scores 0, not 1.
    """
    dist = torch.cdist(text.to(torch.float64), motion.to(torch.float64))
    true = dist.diagonal(dim1=-2, dim2=-1)
    return (dist <= true[..., None]).sum(-1) - 1


class RPrecision(Metric):
    """R-Precision top-1..``top_k``: how often a caption's own motion is among the ``k`` nearest of a batch of 32.

    ``update(text (B, D), motion (B, D))`` collects pairs; ``compute()`` shuffles them with ``seed`` (``None``:
    keep the order of ``update`` calls), cuts consecutive batches of ``batch_size`` pairs, ranks the
    ``batch_size`` motions of a batch by Euclidean distance to each text of that batch and returns
    ``{"top1", ..., "top{k}", "num_samples", "num_dropped"}``. The last ``N mod batch_size`` pairs are dropped
    (Guo et al.'s evaluation loader uses ``drop_last=True``), so every score is over full batches; their
    count is reported. Fewer than ``batch_size`` pairs is a :class:`ConfigError`.
    """

    is_differentiable = False
    higher_is_better = True
    full_state_update = False

    text: list[Tensor]
    motion: list[Tensor]

    def __init__(self, top_k: int = 3, batch_size: int = 32, seed: int | None = 0, **kwargs) -> None:
        super().__init__(**kwargs)
        if not 1 <= top_k <= batch_size:
            raise ValueError(f"need 1 <= top_k <= batch_size, got top_k={top_k}, batch_size={batch_size}")
        self.top_k, self.batch_size, self.seed = top_k, batch_size, seed
        self.add_state("text", [], dist_reduce_fx="cat")
        self.add_state("motion", [], dist_reduce_fx="cat")

    def update(self, text: Tensor, motion: Tensor) -> None:
        _check_pairs(text, motion)
        self.text.append(text.detach().float())
        self.motion.append(motion.detach().float())

    def compute(self) -> dict[str, Tensor]:
        text, motion = _gathered(self.text), _gathered(self.motion)
        n = text.shape[0]
        if n < self.batch_size:
            raise ConfigError(
                f"R-Precision ranks within batches of {self.batch_size} (text, motion) pairs but only {n} "
                f"were given; evaluate at least {self.batch_size} samples"
            )
        if self.seed is not None:
            order = torch.randperm(n, generator=torch.Generator().manual_seed(self.seed)).to(text.device)
            text, motion = text[order], motion[order]
        used = n - n % self.batch_size
        shape = (used // self.batch_size, self.batch_size, text.shape[1])
        ranks = retrieval_ranks(text[:used].reshape(shape), motion[:used].reshape(shape)).flatten()
        out = {f"top{k}": (ranks < k).double().mean() for k in range(1, self.top_k + 1)}
        out["num_samples"] = torch.tensor(used)
        out["num_dropped"] = torch.tensor(n - used)
        return out


class MultimodalDistance(Metric):
    """MM-Dist: mean Euclidean distance between each text embedding and its own motion's embedding.

    Over every pair given (no batching, so no pair is dropped); ``compute()`` returns
    ``{"mm_dist", "num_samples"}``.
    """

    is_differentiable = False
    higher_is_better = False
    full_state_update = False

    total: Tensor
    count: Tensor

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.add_state("total", torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("count", torch.zeros((), dtype=torch.long), dist_reduce_fx="sum")

    def update(self, text: Tensor, motion: Tensor) -> None:
        _check_pairs(text, motion)
        self.total += (text.detach().double() - motion.detach().double()).norm(dim=-1).sum()
        self.count += text.shape[0]

    def compute(self) -> dict[str, Tensor]:
        if int(self.count) == 0:
            raise ValueError("MM-Dist needs at least one (text, motion) pair")
        return {"mm_dist": self.total / self.count, "num_samples": self.count.clone()}


def _check_pairs(text: Tensor, motion: Tensor) -> None:
    if text.dim() != 2 or text.shape != motion.shape:
        raise ValueError(
            f"expected matched (B, D) text and motion embeddings, got {tuple(text.shape)} and {tuple(motion.shape)}"
        )
    if not (torch.isfinite(text).all() and torch.isfinite(motion).all()):
        raise ValueError("retrieval embeddings contain NaN or infinite values")


def _gathered(state: list[Tensor] | Tensor) -> Tensor:
    if isinstance(state, list) and not state:
        return torch.zeros(0, 0)
    return dim_zero_cat(state)
