"""What the network's raw output means, read out as the ``x̂_0`` every sampler and loss works with.

``"x0"`` (the paper's model, the default): the output is ``x̂_0`` itself.
``"v"`` (Salimans & Ho 2022's v-prediction, which is EDM's skip parametrisation for unit-variance data): the
output ``v̂`` is read out as ``x̂_0 = √ᾱ_t x_t − √(1 − ᾱ_t) v̂``. At a small ``t`` the readout is nearly
``x_t`` itself, so the motion's detail that is already in ``x_t`` goes through unless the network changes it;
an x0 output must rebuild that detail at every step (benchmarks/RESULTS.md, "The last steps damp the legs").
Training still prices the readout's x0 error, so the loss, the guidance and the samplers are unchanged.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Literal, get_args

import torch
from torch import Tensor, nn

from motioncraft.diffusion.schedule import GaussianDiffusion
from motioncraft.errors import ConfigError

PredictionType = Literal["x0", "v"]
PREDICTION_TYPES: tuple[str, ...] = get_args(PredictionType)
#: the :class:`GaussianDiffusion` arguments a schedule may give
SCHEDULE_KEYS = ("num_steps", "beta_start", "beta_end", "schedule")


class Prediction(nn.Module):
    """``prediction(output, x_t, t) -> x̂_0`` for a network trained on ``schedule`` (:class:`GaussianDiffusion`
    keyword arguments; only ``"v"`` needs it). ``t`` are training timesteps. Holds no weights: its tables are
    rebuilt from :meth:`to_dict`, so state dicts are the same for every type."""

    sqrt_alphas_cumprod: Tensor
    sqrt_one_minus_alphas_cumprod: Tensor

    def __init__(self, kind: PredictionType = "x0", schedule: Mapping[str, Any] | None = None) -> None:
        super().__init__()
        if kind not in PREDICTION_TYPES:
            raise ConfigError(f"unknown prediction type {kind!r}; expected one of {', '.join(PREDICTION_TYPES)}")
        self.kind = kind
        self.schedule = dict(schedule or {})
        unknown = sorted(set(self.schedule) - set(SCHEDULE_KEYS))
        if unknown:
            raise ConfigError(
                f"unknown prediction schedule key {', '.join(unknown)}; expected {', '.join(SCHEDULE_KEYS)}"
            )
        if kind == "x0":
            return
        diffusion = GaussianDiffusion(**self.schedule)
        self.register_buffer("sqrt_alphas_cumprod", diffusion.sqrt_alphas_cumprod.float(), persistent=False)
        self.register_buffer(
            "sqrt_one_minus_alphas_cumprod", diffusion.sqrt_one_minus_alphas_cumprod.float(), persistent=False
        )

    @property
    def is_x0(self) -> bool:
        return self.kind == "x0"

    def to_dict(self) -> dict[str, Any]:
        return {"type": self.kind, "schedule": dict(self.schedule)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | None) -> Prediction:
        """``None`` (bundles from before this field existed) is the paper's x0 output."""
        if data is None:
            return cls()
        return cls(data.get("type", "x0"), data.get("schedule"))

    def forward(self, output: Tensor, x_t: Tensor, t: Tensor | int) -> Tensor:
        if self.kind == "x0":
            return output
        index = torch.as_tensor(t, device=output.device, dtype=torch.long)
        last = self.sqrt_alphas_cumprod.numel() - 1
        if bool(((index < 0) | (index > last)).any()):
            raise ValueError(f"timesteps must be in 0..{last} for this model's schedule, got {index.tolist()}")
        shape = (-1,) + (1,) * (output.dim() - 1) if index.dim() else ()
        skip = self.sqrt_alphas_cumprod.to(output.dtype)[index].reshape(shape)
        out = self.sqrt_one_minus_alphas_cumprod.to(output.dtype)[index].reshape(shape)
        return skip * x_t - out * output

    def extra_repr(self) -> str:
        return f"type={self.kind!r}"
