"""Shared test helpers for the diffusion tests: an exact x0 oracle for Gaussian data."""

import pytest
import torch

from motioncraft.diffusion.schedule import GaussianDiffusion


class GaussianOracle:
    """The Bayes-optimal x0 predictor E[x0 | x_t] when x0 ~ N(mean, std²) per value."""

    def __init__(self, diffusion: GaussianDiffusion, mean: float, std: float):
        self.diffusion, self.mean, self.var = diffusion, mean, std**2
        self.calls: list[tuple[torch.Tensor, torch.Tensor]] = []

    def __call__(self, x_t: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        self.calls.append((x_t.clone(), t.clone()))
        acp = self.diffusion.gather("alphas_cumprod", t, x_t)
        a = acp.sqrt()
        return self.mean + a * self.var / (acp * self.var + 1 - acp) * (x_t - a * self.mean)


@pytest.fixture
def diffusion() -> GaussianDiffusion:
    return GaussianDiffusion()


@pytest.fixture
def oracle(diffusion):
    return GaussianOracle(diffusion, mean=1.5, std=0.5)
