"""Gaussian diffusion: noise schedule, forward process, posterior, respacing and the masked x0 loss.

MotionCraft's network predicts ``x_0`` (docs/design.md §4): 1000 steps, linear betas 1e-4 → 0.02.
The schedule is kept in float64 on the CPU and cast to the tensor's device and dtype at use.
Indices ``t`` given to the methods are positions in *this* schedule (``0 .. num_steps-1``); for a
respaced schedule :meth:`GaussianDiffusion.model_timesteps` maps them back to the training
timesteps the network was conditioned on.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from types import MappingProxyType

import torch
from torch import Tensor

from motioncraft.errors import ConfigError


def _linear_betas(num_steps: int, beta_start: float, beta_end: float) -> Tensor:
    return torch.linspace(beta_start, beta_end, num_steps, dtype=torch.float64)


def _cosine_betas(num_steps: int, beta_start: float, beta_end: float) -> Tensor:
    """Nichol & Dhariwal (2021) cosine schedule; ``beta_start``/``beta_end`` are not used."""
    s = 0.008
    steps = torch.arange(num_steps + 1, dtype=torch.float64) / num_steps
    f = torch.cos((steps + s) / (1 + s) * math.pi / 2) ** 2
    return (1 - f[1:] / f[:-1]).clamp(max=0.999)


#: Beta schedules by name (``schedule=`` of :class:`GaussianDiffusion`).
BETA_SCHEDULES: Mapping[str, Callable[[int, float, float], Tensor]] = MappingProxyType(
    {"linear": _linear_betas, "cosine": _cosine_betas}
)


def _leading(num_steps: int, count: int) -> list[int]:
    # improved-diffusion's "ddimN" / diffusers' "leading": 0, s, 2s, ... (1000 → 50: 0, 20, ..., 980)
    stride = num_steps // count
    return [i * stride for i in range(count)]


def _trailing(num_steps: int, count: int) -> list[int]:
    # diffusers' "trailing": always includes the last (noisiest) step
    return sorted({round(num_steps - i * num_steps / count) - 1 for i in range(count)})


#: How :func:`space_timesteps` picks ``count`` of ``num_steps`` timesteps.
SPACINGS: Mapping[str, Callable[[int, int], list[int]]] = MappingProxyType({"leading": _leading, "trailing": _trailing})


def space_timesteps(num_steps: int, count: int, spacing: str = "leading") -> list[int]:
    """Pick ``count`` timesteps of a ``num_steps`` schedule, ascending.

    ``"leading"`` (default) is what the authors used for DDIM-50: ``0, 20, ..., 980``;
    ``"trailing"`` ends at ``num_steps - 1``.
    """
    if spacing not in SPACINGS:
        raise ConfigError(f"unknown timestep spacing {spacing!r}; expected one of {', '.join(SPACINGS)}")
    if not isinstance(count, int) or not 1 <= count <= num_steps:
        raise ConfigError(f"number of sampling steps must be an integer in 1..{num_steps}, got {count!r}")
    return SPACINGS[spacing](num_steps, count)


class GaussianDiffusion:
    """A discrete Gaussian diffusion process ``q(x_t | x_0) = N(sqrt(ᾱ_t) x_0, (1 - ᾱ_t) I)``."""

    def __init__(
        self,
        num_steps: int = 1000,
        beta_start: float = 1e-4,
        beta_end: float = 0.02,
        schedule: str = "linear",
    ) -> None:
        if schedule not in BETA_SCHEDULES:
            raise ConfigError(f"unknown beta schedule {schedule!r}; expected one of {', '.join(BETA_SCHEDULES)}")
        if not isinstance(num_steps, int) or num_steps < 1:
            raise ConfigError(f"num_steps must be a positive integer, got {num_steps!r}")
        if not 0 < beta_start <= beta_end < 1:
            raise ConfigError(f"betas must satisfy 0 < beta_start <= beta_end < 1, got {beta_start} and {beta_end}")
        self._setup(BETA_SCHEDULES[schedule](num_steps, beta_start, beta_end), torch.arange(num_steps))

    @classmethod
    def from_betas(
        cls, betas: Tensor | Sequence[float], timesteps: Tensor | Sequence[int] | None = None
    ) -> GaussianDiffusion:
        """Build from explicit betas; ``timesteps`` are the training timesteps of each step (default ``0..N-1``)."""
        betas = torch.as_tensor(betas, dtype=torch.float64).flatten()
        if betas.numel() == 0 or not bool(((betas > 0) & (betas < 1)).all()):
            raise ConfigError("betas must be a non-empty sequence of values in (0, 1)")
        timesteps = torch.arange(betas.numel()) if timesteps is None else torch.as_tensor(timesteps, dtype=torch.long)
        if timesteps.shape != betas.shape:
            raise ConfigError(f"got {betas.numel()} betas but {timesteps.numel()} timesteps")
        self = cls.__new__(cls)
        self._setup(betas, timesteps)
        return self

    def _setup(self, betas: Tensor, timesteps: Tensor) -> None:
        self.betas = betas
        self.timesteps = timesteps.to(torch.long)
        alphas = 1.0 - betas
        self.alphas_cumprod = torch.cumprod(alphas, 0)
        self.alphas_cumprod_prev = torch.cat([torch.ones(1, dtype=torch.float64), self.alphas_cumprod[:-1]])
        self.sqrt_alphas_cumprod = self.alphas_cumprod.sqrt()
        self.sqrt_one_minus_alphas_cumprod = (1.0 - self.alphas_cumprod).sqrt()
        self.sqrt_recip_alphas_cumprod = (1.0 / self.alphas_cumprod).sqrt()
        self.sqrt_recipm1_alphas_cumprod = (1.0 / self.alphas_cumprod - 1).sqrt()
        self.posterior_variance = betas * (1.0 - self.alphas_cumprod_prev) / (1.0 - self.alphas_cumprod)
        # the posterior variance is 0 at t = 0; clip its log as improved-diffusion does
        first = self.posterior_variance[1:2] if len(betas) > 1 else betas[:1]
        self.posterior_log_variance_clipped = torch.cat([first, self.posterior_variance[1:]]).log()
        self.posterior_mean_coef1 = betas * self.alphas_cumprod_prev.sqrt() / (1.0 - self.alphas_cumprod)
        self.posterior_mean_coef2 = (1.0 - self.alphas_cumprod_prev) * alphas.sqrt() / (1.0 - self.alphas_cumprod)
        self._cast: dict[tuple[str, torch.device, torch.dtype], Tensor] = {}

    @property
    def num_steps(self) -> int:
        return int(self.betas.numel())

    def __repr__(self) -> str:
        t = self.timesteps
        return f"{type(self).__name__}(num_steps={self.num_steps}, timesteps={int(t[0])}..{int(t[-1])})"

    # ---------------------------------------------------------------- helpers
    def gather(self, name: str, t: Tensor | int, like: Tensor) -> Tensor:
        """Schedule array ``name`` at indices ``t`` (``(B,)`` or scalar), shaped to broadcast against ``like``."""
        key = (name, like.device, like.dtype)
        values = self._cast.get(key)
        if values is None:
            values = getattr(self, name).to(like.dtype).to(like.device)
            self._cast[key] = values
        # a Python index selects without a host-to-device copy (the samplers' per-step case)
        out = values[t] if isinstance(t, int) else values[torch.as_tensor(t, device=like.device, dtype=torch.long)]
        return out.reshape(out.shape + (1,) * (like.dim() - out.dim()))

    def model_timesteps(self, t: Tensor | int) -> Tensor:
        """Map schedule indices to the training timesteps the network expects (identity unless respaced)."""
        t = torch.as_tensor(t, dtype=torch.long)
        return self.gather("timesteps", t, t)

    def respace(self, keep: Sequence[int] | Tensor) -> GaussianDiffusion:
        """A shorter process that visits only the steps ``keep`` (indices of this one) with the same ᾱ there."""
        keep = torch.as_tensor(sorted({int(k) for k in keep}), dtype=torch.long)
        if keep.numel() == 0 or keep[0] < 0 or keep[-1] >= self.num_steps:
            raise ConfigError(f"respaced steps must be a non-empty subset of 0..{self.num_steps - 1}")
        acp = self.alphas_cumprod[keep]
        prev = torch.cat([torch.ones(1, dtype=torch.float64), acp[:-1]])
        return GaussianDiffusion.from_betas(1.0 - acp / prev, self.timesteps[keep])

    def sample_timesteps(
        self, batch_size: int, *, generator: torch.Generator | None = None, device: torch.device | str | None = None
    ) -> Tensor:
        """Uniform random training indices ``(batch_size,)``."""
        return torch.randint(0, self.num_steps, (batch_size,), generator=generator, device=device)

    # ---------------------------------------------------------------- process
    def q_sample(
        self, x0: Tensor, t: Tensor | int, noise: Tensor | None = None, *, generator: torch.Generator | None = None
    ) -> Tensor:
        """Draw ``x_t ~ q(x_t | x_0)``; ``noise`` defaults to a fresh draw from ``generator``."""
        if noise is None:
            noise = torch.randn(x0.shape, generator=generator, device=x0.device, dtype=x0.dtype)
        return (
            self.gather("sqrt_alphas_cumprod", t, x0) * x0 + self.gather("sqrt_one_minus_alphas_cumprod", t, x0) * noise
        )

    def posterior_mean_variance(self, x0: Tensor, x_t: Tensor, t: Tensor | int) -> tuple[Tensor, Tensor, Tensor]:
        """Mean, variance and clipped log-variance of ``q(x_{t-1} | x_t, x_0)``."""
        mean = self.gather("posterior_mean_coef1", t, x_t) * x0 + self.gather("posterior_mean_coef2", t, x_t) * x_t
        return mean, self.gather("posterior_variance", t, x_t), self.gather("posterior_log_variance_clipped", t, x_t)

    def predict_noise_from_x0(self, x_t: Tensor, t: Tensor | int, x0: Tensor) -> Tensor:
        """The noise ``ε`` for which ``q_sample(x0, t, ε) == x_t``."""
        return (self.gather("sqrt_recip_alphas_cumprod", t, x_t) * x_t - x0) / self.gather(
            "sqrt_recipm1_alphas_cumprod", t, x_t
        )

    def predict_x0_from_noise(self, x_t: Tensor, t: Tensor | int, noise: Tensor) -> Tensor:
        """Inverse of :meth:`predict_noise_from_x0`."""
        return (
            self.gather("sqrt_recip_alphas_cumprod", t, x_t) * x_t
            - self.gather("sqrt_recipm1_alphas_cumprod", t, x_t) * noise
        )


def x0_loss(
    pred: Tensor,
    target: Tensor,
    dim_mask: Tensor | None = None,
    frame_mask: Tensor | None = None,
    weights: Tensor | None = None,
    row_weights: Tensor | None = None,
) -> Tensor:
    """Mean squared error over the present dims of the valid frames only.

    ``pred``/``target`` are ``(B, F, D)``; ``dim_mask`` is ``(D,)`` or ``(B, D)`` (True = the dataset
    has this value, e.g. False for the face of HumanML3D); ``frame_mask`` is ``(B, F)`` (True =
    real frame, False = padding). Masked-out entries contribute neither to the loss nor to the
    gradient, whatever they hold (even NaN). The mean is over all valid entries of the batch;
    with none valid the loss is 0. ``weights`` ``(D,)`` scales each value's squared error and
    ``row_weights`` ``(B,)`` each sample's (e.g. by its timestep): a weighted mean, whose normaliser is
    the weight summed over the valid entries.
    """
    if pred.shape != target.shape or pred.dim() != 3:
        raise ValueError(f"pred and target must both be (B, F, D), got {tuple(pred.shape)} and {tuple(target.shape)}")
    batch, frames, dims = pred.shape
    valid = torch.ones(batch, frames, dims, dtype=torch.bool, device=pred.device)
    if dim_mask is not None:
        if dim_mask.shape not in {(dims,), (batch, dims)}:
            raise ValueError(f"dim_mask must be ({dims},) or ({batch}, {dims}), got {tuple(dim_mask.shape)}")
        valid = valid & dim_mask.to(device=pred.device, dtype=torch.bool).reshape(
            -1 if dim_mask.dim() == 2 else 1, 1, dims
        )
    if frame_mask is not None:
        if frame_mask.shape != (batch, frames):
            raise ValueError(f"frame_mask must be ({batch}, {frames}), got {tuple(frame_mask.shape)}")
        valid = valid & frame_mask.to(device=pred.device, dtype=torch.bool)[..., None]
    # where(), not multiplication: a NaN/inf in a masked-out entry must not leak into loss or gradient
    squared = torch.where(valid, pred - target, torch.zeros((), dtype=pred.dtype, device=pred.device)).square()
    if weights is None and row_weights is None:
        return squared.sum() / valid.sum().clamp(min=1).to(pred.dtype)
    w = torch.ones((), dtype=pred.dtype, device=pred.device)
    if weights is not None:
        if weights.shape != (dims,):
            raise ValueError(f"weights must be ({dims},), got {tuple(weights.shape)}")
        w = w * weights.to(device=pred.device, dtype=pred.dtype)
    if row_weights is not None:
        if row_weights.shape != (batch,):
            raise ValueError(f"row_weights must be ({batch},), got {tuple(row_weights.shape)}")
        w = w * row_weights.to(device=pred.device, dtype=pred.dtype)[:, None, None]
    return (squared * w).sum() / (valid.to(pred.dtype) * w).sum().clamp(min=1e-12)
