"""DDIM sampling (Song et al. 2021) on a respaced schedule; the authors used 50 steps with η = 0."""

from __future__ import annotations

import torch
from torch import Tensor

from motioncraft.diffusion.sampling import Sampler, randn
from motioncraft.diffusion.schedule import GaussianDiffusion, space_timesteps
from motioncraft.errors import ConfigError


class DDIMSampler(Sampler):
    """Deterministic (``eta=0``) or stochastic (``eta>0``; ``eta=1`` ≈ DDPM) DDIM over ``num_steps`` steps."""

    def __init__(
        self, diffusion: GaussianDiffusion, num_steps: int = 50, eta: float = 0.0, *, spacing: str = "leading"
    ) -> None:
        if not eta >= 0:
            raise ConfigError(f"DDIM eta must be >= 0, got {eta!r}")
        self.schedule = diffusion.respace(space_timesteps(diffusion.num_steps, num_steps, spacing))
        self.eta = float(eta)

    def step(self, x_t: Tensor, x0: Tensor, index: int, generator: torch.Generator | None) -> Tensor:
        s = self.schedule
        eps = s.predict_noise_from_x0(x_t, index, x0)
        a, a_prev = float(s.alphas_cumprod[index]), float(s.alphas_cumprod_prev[index])
        sigma = self.eta * ((1 - a_prev) / (1 - a) * (1 - a / a_prev)) ** 0.5
        x = a_prev**0.5 * x0 + max(1 - a_prev - sigma**2, 0.0) ** 0.5 * eps
        if sigma > 0 and index > 0:
            x = x + sigma * randn(x_t.shape, generator, x_t)
        return x
