"""Diversity: the average Euclidean distance between random pairs of (generated) motion embeddings."""

from __future__ import annotations

import torch
from torch import Tensor
from torchmetrics import Metric
from torchmetrics.utilities import dim_zero_cat

__all__ = ["Diversity", "diversity"]


def diversity(features: Tensor, num_pairs: int | None = 300, seed: int = 0) -> tuple[Tensor, int]:
    """``(mean pairwise distance, number of pairs used)`` of ``(N, D)`` features.

    With ``N >= num_pairs`` this is MDM's / Guo et al.'s protocol: two independent draws of ``num_pairs``
    indices without replacement (seeded; a pair may repeat an index, as theirs may) and the mean distance
    of the ``num_pairs`` pairs they form. With fewer samples (where that protocol cannot run) or with
    ``num_pairs=None`` it is the exact mean over all ``N (N - 1) / 2`` pairs ``i < j``.
    """
    x = features.to(torch.float64)
    n = x.shape[0]
    if x.dim() != 2 or n < 2:
        raise ValueError(f"Diversity needs (N >= 2, D) features, got {tuple(x.shape)}")
    if num_pairs is not None and n >= num_pairs:
        g = torch.Generator().manual_seed(seed)
        first = torch.randperm(n, generator=g)[:num_pairs].to(x.device)
        second = torch.randperm(n, generator=g)[:num_pairs].to(x.device)
        return (x[first] - x[second]).norm(dim=-1).mean(), num_pairs
    return torch.pdist(x).mean(), n * (n - 1) // 2


class Diversity(Metric):
    """DDP-safe wrapper of :func:`diversity`: ``update(features (B, D))``, ``compute() -> {"diversity",
    "num_samples", "num_pairs"}``."""

    is_differentiable = False
    higher_is_better = True
    full_state_update = False

    features: list[Tensor]

    def __init__(self, num_pairs: int | None = 300, seed: int = 0, **kwargs) -> None:
        super().__init__(**kwargs)
        if num_pairs is not None and num_pairs < 1:
            raise ValueError(f"num_pairs must be positive or None, got {num_pairs}")
        self.num_pairs, self.seed = num_pairs, seed
        self.add_state("features", [], dist_reduce_fx="cat")

    def update(self, features: Tensor) -> None:
        if features.dim() != 2:
            raise ValueError(f"expected (B, D) features, got {tuple(features.shape)}")
        if not torch.isfinite(features).all():
            raise ValueError("Diversity features contain NaN or infinite values")
        self.features.append(features.detach().float())

    def compute(self) -> dict[str, Tensor]:
        if isinstance(self.features, list) and not self.features:
            raise ValueError("Diversity needs at least 2 samples, got 0")
        x = dim_zero_cat(self.features)
        value, pairs = diversity(x, self.num_pairs, self.seed)
        return {"diversity": value, "num_samples": torch.tensor(x.shape[0]), "num_pairs": torch.tensor(pairs)}
