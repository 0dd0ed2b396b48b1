"""Fréchet distance between two sets of embeddings (FID, FID_H, FID_B) as a DDP-safe torchmetrics ``Metric``.

The states are running sums (``Σx``, ``Σxxᵀ``, ``n``) in float64 for the real and the generated set, reduced by
summation across processes, so memory does not grow with the number of samples.
"""

from __future__ import annotations

import warnings

import torch
from torch import Tensor
from torchmetrics import Metric

__all__ = ["FrechetDistance", "frechet_distance", "gaussian_stats"]

#: a per-dimension std below this is treated as 1 when standardising (a constant feature stays constant)
_MIN_STD = 1e-8


def frechet_distance(mu1: Tensor, sigma1: Tensor, mu2: Tensor, sigma2: Tensor) -> Tensor:
    """``‖μ1 − μ2‖² + tr(Σ1 + Σ2 − 2 (Σ1 Σ2)^½)`` in float64 (a 0-dim tensor, clamped at 0).

    ``tr((Σ1 Σ2)^½)`` is the sum of the square roots of the eigenvalues of the symmetric PSD matrix
    ``Σ1^½ Σ2 Σ1^½``, which has the same eigenvalues as ``Σ1 Σ2``; ``eigh``/``eigvalsh`` on symmetric
    matrices keep this real and stable where a general ``sqrtm`` of ``Σ1 Σ2`` can turn complex.
    """
    mu1, mu2, sigma1, sigma2 = (t.to(torch.float64) for t in (mu1, mu2, sigma1, sigma2))
    if mu1.shape != mu2.shape or mu1.dim() != 1:
        raise ValueError(f"means must be equal 1-D shapes, got {tuple(mu1.shape)} and {tuple(mu2.shape)}")
    d = mu1.shape[0]
    if sigma1.shape != (d, d) or sigma2.shape != (d, d):
        raise ValueError(f"covariances must be ({d}, {d}), got {tuple(sigma1.shape)} and {tuple(sigma2.shape)}")
    root1 = _psd_sqrt(sigma1)
    inner = root1 @ sigma2 @ root1
    eigenvalues = torch.linalg.eigvalsh(0.5 * (inner + inner.T)).clamp_min(0.0)
    diff = mu1 - mu2
    value = diff @ diff + torch.trace(sigma1) + torch.trace(sigma2) - 2.0 * eigenvalues.sqrt().sum()
    return value.clamp_min(0.0)


def gaussian_stats(features: Tensor) -> tuple[Tensor, Tensor]:
    """Mean ``(D,)`` and unbiased covariance ``(D, D)`` (as ``numpy.cov``) of ``(N, D)`` features, in float64."""
    x = features.to(torch.float64)
    if x.dim() != 2 or x.shape[0] < 2:
        raise ValueError(f"need (N >= 2, D) features, got {tuple(x.shape)}")
    return x.mean(0), torch.cov(x.T, correction=1).reshape(x.shape[1], x.shape[1])


def _psd_sqrt(matrix: Tensor) -> Tensor:
    eigenvalues, vectors = torch.linalg.eigh(0.5 * (matrix + matrix.T))
    return (vectors * eigenvalues.clamp_min(0.0).sqrt()) @ vectors.T


class FrechetDistance(Metric):
    """FID between real and generated embeddings of width ``num_features``.

    ``update(features (N, D), real=True|False)`` adds samples to one side; ``compute()`` returns
    ``{"fid", "num_real", "num_generated"}``. With ``standardize=True`` both sets are z-scored with ONE
    shared transform, the real set's per-dimension mean and std (use it when the dimensions have unrelated
    units, as the pose statistics of :mod:`motioncraft.evaluation.features` do); ``min_std`` floors that std
    (a float or a ``(D,)`` tensor), so a dimension the real set holds nearly constant cannot turn differences
    below what the features resolve into an arbitrarily large score (without it, a std below 1e-8 counts
    as 1, i.e. a constant dimension is compared unscaled). Never z-score the two sets
    separately: that erases exactly the mean and scale differences FID measures (a flaw of the authors'
    evaluation, docs/design.md §8). A ``UserWarning`` is raised when a set has fewer samples than dimensions
    (singular covariance, strongly biased score): report the sample counts with the figure.
    """

    is_differentiable = False
    higher_is_better = False
    full_state_update = False

    real_sum: Tensor
    real_outer: Tensor
    real_count: Tensor
    generated_sum: Tensor
    generated_outer: Tensor
    generated_count: Tensor

    def __init__(
        self, num_features: int, *, standardize: bool = False, min_std: float | Tensor | None = None, **kwargs
    ) -> None:
        super().__init__(**kwargs)
        if not isinstance(num_features, int) or num_features < 1:
            raise ValueError(f"num_features must be a positive integer, got {num_features!r}")
        self.num_features = num_features
        self.standardize = bool(standardize)
        floor = None if min_std is None else torch.as_tensor(min_std, dtype=torch.float64)
        if floor is not None and (not torch.isfinite(floor).all() or (floor <= 0).any()):
            raise ValueError(f"min_std must be positive, got {min_std!r}")
        if floor is not None and floor.dim() > 0 and floor.shape != (num_features,):
            raise ValueError(f"min_std must be a number or ({num_features},), got shape {tuple(floor.shape)}")
        self.min_std = floor
        for side in ("real", "generated"):
            self.add_state(f"{side}_sum", torch.zeros(num_features, dtype=torch.float64), dist_reduce_fx="sum")
            self.add_state(
                f"{side}_outer", torch.zeros(num_features, num_features, dtype=torch.float64), dist_reduce_fx="sum"
            )
            self.add_state(f"{side}_count", torch.zeros((), dtype=torch.long), dist_reduce_fx="sum")

    def update(self, features: Tensor, real: bool) -> None:
        if features.dim() != 2 or features.shape[1] != self.num_features:
            raise ValueError(f"expected (N, {self.num_features}) features, got {tuple(features.shape)}")
        x = features.detach().to(torch.float64)
        if not torch.isfinite(x).all():
            raise ValueError("FID features contain NaN or infinite values")
        side = "real" if real else "generated"
        setattr(self, f"{side}_sum", getattr(self, f"{side}_sum") + x.sum(0))
        setattr(self, f"{side}_outer", getattr(self, f"{side}_outer") + x.T @ x)
        setattr(self, f"{side}_count", getattr(self, f"{side}_count") + x.shape[0])

    def _moments(self, side: str) -> tuple[Tensor, Tensor, int]:
        n = int(getattr(self, f"{side}_count"))
        total, outer = getattr(self, f"{side}_sum"), getattr(self, f"{side}_outer")
        mean = total / n
        cov = (outer - n * torch.outer(mean, mean)) / (n - 1)
        return mean, 0.5 * (cov + cov.T), n

    def compute(self) -> dict[str, Tensor]:
        n_real, n_gen = int(self.real_count), int(self.generated_count)
        if n_real < 2 or n_gen < 2:
            raise ValueError(f"FID needs at least 2 real and 2 generated samples, got {n_real} and {n_gen}")
        if min(n_real, n_gen) < self.num_features:
            warnings.warn(
                f"FID over {n_real} real and {n_gen} generated samples of {self.num_features}-dim features: "
                "fewer samples than dimensions make the covariance singular and the score biased; "
                "report these counts with the figure",
                UserWarning,
                stacklevel=2,
            )
        mu_r, cov_r, _ = self._moments("real")
        mu_g, cov_g, _ = self._moments("generated")
        if self.standardize:
            shift = mu_r
            scale = cov_r.diagonal().clamp_min(0.0).sqrt()
            if self.min_std is None:
                scale = torch.where(scale > _MIN_STD, scale, torch.ones_like(scale))
            else:
                scale = torch.maximum(scale, self.min_std.to(scale.device).expand_as(scale))
            mu_r, mu_g = (mu_r - shift) / scale, (mu_g - shift) / scale
            outer_scale = torch.outer(scale, scale)
            cov_r, cov_g = cov_r / outer_scale, cov_g / outer_scale
        return {
            "fid": frechet_distance(mu_r, cov_r, mu_g, cov_g),
            "num_real": torch.tensor(n_real),
            "num_generated": torch.tensor(n_gen),
        }
