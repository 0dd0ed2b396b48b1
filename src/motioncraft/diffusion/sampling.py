"""What every sampler shares: the denoiser contract, seeding, inpainting and the reverse loop.

A sampler never sees the model class. It calls a :class:`Denoiser` ``(x_t, t, **model_kwargs) ->
x0_pred`` where ``t`` holds the *training* timesteps ``(B,)`` (also for respaced schedules), so a
backbone, a classifier-free-guidance wrapper or a test oracle all fit.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol

import torch
from torch import Tensor

from motioncraft.diffusion.schedule import GaussianDiffusion
from motioncraft.errors import ConfigError

#: ``(known_x0 (B, F, D), known_mask (B, F, D) bool)``: values to keep fixed, True where known.
Inpaint = tuple[Tensor, Tensor]
#: Called after each step as ``progress(steps_done, total_steps)``.
Progress = Callable[[int, int], None]
#: One reverse step ``(x_t, x0_pred, index, generator) -> x_{index-1}`` (see :meth:`Sampler.step`).
Step = Callable[[Tensor, Tensor, int, "torch.Generator | None"], Tensor]


class Correction(Protocol):
    """Edits each ``x_0`` prediction before the step uses it: ``(x_t, x0_pred, index) -> x0``.

    ``index`` is the schedule index (``num_steps - 1`` down to 0; at 0 the step returns ``x0`` itself, so what
    the last call returns is the sample). Constraint imputation, projection and gradient guidance plug in here
    (:mod:`motioncraft.generation.constraints`); a correction that needs gradients enables them itself.
    """

    def __call__(self, x_t: Tensor, x0: Tensor, index: int) -> Tensor: ...


class Denoiser(Protocol):
    """Anything that predicts ``x_0`` from a noisy sample and its training timesteps."""

    def __call__(self, x_t: Tensor, t: Tensor, **kwargs: Any) -> Tensor: ...


class PinnedDenoiser:
    """A :class:`Denoiser` whose prediction holds ``value`` wherever ``mask`` (broadcast to ``x_0``) is True.

    For values the training data never had (a model's ``present`` False: face shape everywhere, face and jaw
    in HumanML3D): they got no gradient, so the network's prediction there is arbitrary, and feeding it back
    step after step lets it drift far from anything training saw (and into the output). Pinned at every step
    to the value training used for them (0 in normalised space), their ``x_t`` stays exactly the noised
    neutral value that training fed the network, and the sample ends on it.
    """

    def __init__(self, denoiser: Denoiser, mask: Tensor, value: float = 0.0) -> None:
        if mask.dtype != torch.bool:
            raise ValueError(f"the pinned mask must be a bool tensor, got {mask.dtype}")
        self.denoiser, self.mask, self.value = denoiser, mask, float(value)

    def __call__(self, x_t: Tensor, t: Tensor, **kwargs: Any) -> Tensor:
        x0 = self.denoiser(x_t, t, **kwargs)
        return x0.masked_fill(self.mask.to(x0.device), self.value)


def make_generator(
    generator: torch.Generator | int | None, device: torch.device | str | None = None
) -> torch.Generator | None:
    """A ``torch.Generator`` on ``device`` from a generator, a seed, or ``None`` (use torch's global RNG)."""
    if generator is None or isinstance(generator, torch.Generator):
        return generator
    if isinstance(generator, bool) or not isinstance(generator, int):
        raise ConfigError(f"seed must be an integer or a torch.Generator, got {generator!r}")
    return torch.Generator(device=torch.device(device or "cpu")).manual_seed(generator)


def randn(shape: Sequence[int], generator: torch.Generator | None, like: Tensor) -> Tensor:
    """Standard normal noise on ``like``'s device and dtype, drawn from ``generator``."""
    return torch.randn(tuple(shape), generator=generator, device=like.device, dtype=like.dtype)


class Sampler(ABC):
    """Base of the reverse-process samplers: subclasses implement one :meth:`step`."""

    #: the (possibly respaced) schedule the sampler walks backwards
    schedule: GaussianDiffusion

    @abstractmethod
    def step(self, x_t: Tensor, x0: Tensor, index: int, generator: torch.Generator | None) -> Tensor:
        """One reverse step from schedule index ``index`` to ``index - 1`` given the predicted ``x0``."""

    def stepper(self) -> Step:
        """The step function of one :meth:`sample` call; :meth:`step` unless overridden.

        A multistep solver returns a fresh closure that keeps the earlier predictions of that call, so the
        sampler itself holds no per-call state and one instance can serve several calls.
        """
        return self.step

    @property
    def num_steps(self) -> int:
        return self.schedule.num_steps

    @torch.no_grad()
    def sample(
        self,
        denoiser: Denoiser,
        shape: Sequence[int],
        *,
        generator: torch.Generator | int | None = None,
        progress: Progress | None = None,
        x_T: Tensor | None = None,
        inpaint: Inpaint | None = None,
        device: torch.device | str | None = None,
        dtype: torch.dtype | None = None,
        model_kwargs: Mapping[str, Any] | None = None,
        correct: Correction | None = None,
    ) -> Tensor:
        """Run the reverse process from noise to a sample of ``shape`` (e.g. ``(B, F, 322)``).

        All randomness (initial noise, step noise, inpainting noise) comes from ``generator``, which
        may be a seed; with the same seed and device the result is bit-identical. The device is
        ``device``, else ``x_T``'s, else the generator's, else the CPU: pass the model's device.
        ``dtype`` defaults to ``x_T``'s, else float32.
        ``inpaint=(known_x0, known_mask)`` keeps the known values: before every denoiser call they
        are replaced by ``q_sample(known_x0, t)``, and the result holds ``known_x0`` exactly there.
        ``correct`` (a :class:`Correction`) edits every ``x_0`` prediction before the step uses it.
        """
        shape = tuple(int(s) for s in shape)
        if device is None:
            device = (
                x_T.device if x_T is not None else generator.device if isinstance(generator, torch.Generator) else "cpu"
            )
        device = torch.device(device)
        dtype = dtype or (x_T.dtype if x_T is not None else torch.float32)
        gen = make_generator(generator, device)
        if gen is not None and gen.device.type != device.type:
            raise ConfigError(f"the generator lives on {gen.device} but sampling runs on {device}; create it there")
        if x_T is None:
            x = torch.randn(shape, generator=gen, device=device, dtype=dtype)
        else:
            if tuple(x_T.shape) != shape:
                raise ValueError(f"x_T has shape {tuple(x_T.shape)}, expected {shape}")
            x = x_T.to(device=device, dtype=dtype)
        known = _check_inpaint(inpaint, x)
        kwargs = dict(model_kwargs or {})
        total = self.num_steps
        step = self.stepper()
        for done, index in enumerate(range(total - 1, -1, -1), start=1):
            t = torch.full((shape[0],), index, dtype=torch.long, device=device)
            if known is not None:
                x = torch.where(known[1], self.schedule.q_sample(known[0], t, randn(x.shape, gen, x)), x)
            x0 = denoiser(x, self.schedule.model_timesteps(t), **kwargs)
            if tuple(x0.shape) != shape:
                raise ValueError(f"the denoiser returned shape {tuple(x0.shape)}, expected {shape}")
            if correct is not None:
                x0 = correct(x, x0, index)
            x = step(x, x0.to(dtype), index, gen)
            if progress is not None:
                progress(done, total)
        if known is not None:
            x = torch.where(known[1], known[0], x)
        return x


def _check_inpaint(inpaint: Inpaint | None, x: Tensor) -> tuple[Tensor, Tensor] | None:
    if inpaint is None:
        return None
    try:
        known_x0, known_mask = inpaint
    except (TypeError, ValueError):
        raise ValueError("inpaint must be a pair (known_x0, known_mask)") from None
    if tuple(known_x0.shape) != tuple(x.shape):
        raise ValueError(f"inpaint known_x0 has shape {tuple(known_x0.shape)}, expected {tuple(x.shape)}")
    if known_mask.dtype != torch.bool:
        raise ValueError(f"inpaint known_mask must be a bool tensor, got {known_mask.dtype}")
    try:
        mask = known_mask.to(x.device).expand(x.shape)
    except RuntimeError:
        raise ValueError(
            f"inpaint known_mask of shape {tuple(known_mask.shape)} does not broadcast to {tuple(x.shape)}"
        ) from None
    return known_x0.to(device=x.device, dtype=x.dtype), mask
