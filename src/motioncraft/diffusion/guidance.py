"""Classifier-free guidance with several conditions, each with its own (possibly timestep-dependent) weight.

The model is seen through one contract, :class:`ConditionedModel`: ``model(x_t, t, active)``
where ``active`` maps each condition name to a ``(B,)`` bool tensor, True where that row uses the
condition. Training uses the same contract with :func:`condition_dropout` masks, so the null
condition the model learns is exactly the one guidance asks for.

Guidance is a sum of terms in ``x_0`` space, each term a pair of condition sets and a weight::

    x̂ = x̂_∅ + Σ_k w_k(t) · (x̂_{on_k} − x̂_{off_k})

Two forms are offered (:data:`GUIDANCE_FORMS`). The independent one (:func:`compositional_terms`, Liu
et al. 2022 "Compositional Visual Generation") uses ``on_k = {c_k}``, ``off_k = ∅``, i.e. ``x̂ = x̂_∅ +
Σ_i w_i(t)·(x̂_{c_i} − x̂_∅)``, which is ordinary CFG for one condition (weight 1: the conditional output,
weight 0: the unconditional one); it never evaluates two conditions together. The nested one
(:func:`nested_terms`) is the hierarchical form ``x̂_∅ + w_1(x̂_{c1} − x̂_∅) + w_2(x̂_{c1,c2} − x̂_{c1}) +
…`` for conditions that build on another (a speech branch on a text backbone): its last pass sees every
condition at once, as stage-2 training mostly does. Both cost one pass per term plus the null pass. All
condition sets are evaluated in one model call with a stacked batch (set-major: row ``k·B + b`` is sample
``b`` under set ``k``) unless ``max_batch`` asks for smaller calls.

Weights are computed in float32 on the tensors' device (float64 is unavailable on some accelerators, e.g.
Apple's MPS).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Protocol

import torch
from torch import Tensor

from motioncraft.errors import ConfigError

#: A guidance weight: a constant or a schedule ``w(t)`` of the training timesteps ``t`` ``(B,)``.
Weight = float | Callable[[Tensor], Tensor | float]
ConditionSet = frozenset[str]


class ConditionedModel(Protocol):
    """``model(x_t (N, ...), t (N,), active={name: (N,) bool}) -> x0_pred (N, ...)``."""

    def __call__(self, x_t: Tensor, t: Tensor, active: Mapping[str, Tensor]) -> Tensor: ...


@dataclass(frozen=True)
class LinearGuidanceSchedule:
    """``w(t) = start + slope · t / num_steps``: guidance that grows with the noise level."""

    start: float = 1.0
    slope: float = 6.5
    num_steps: int = 1000

    def __call__(self, t: Tensor) -> Tensor:
        return self.start + self.slope * t.to(torch.float32) / self.num_steps


def motioncraft_guidance_schedule(num_steps: int = 1000) -> LinearGuidanceSchedule:
    """The authors' text-guidance schedule ``w(t) = 1 + 6.5 · t / T`` for a model of ``T`` diffusion steps.

    Their code has ``T = 1000``; the weight goes from 1 at ``t = 0`` to 7.5 at ``t = T`` whatever the model's
    own step count (``t`` are training timesteps, also when sampling on a respaced schedule).
    """
    if isinstance(num_steps, bool) or not isinstance(num_steps, int) or num_steps < 1:
        raise ConfigError(f"the guidance schedule needs a positive number of diffusion steps, got {num_steps!r}")
    return LinearGuidanceSchedule(start=1.0, slope=6.5, num_steps=num_steps)


@dataclass(frozen=True)
class GuidanceTerm:
    """``weight(t) · (x̂_on − x̂_off)``."""

    on: ConditionSet
    off: ConditionSet
    weight: Weight


def compositional_terms(weights: Mapping[str, Weight]) -> tuple[GuidanceTerm, ...]:
    """``x̂_∅ + Σ_i w_i(t)·(x̂_{c_i} − x̂_∅)`` — each condition guided on its own against the null."""
    return tuple(GuidanceTerm(frozenset({name}), frozenset(), w) for name, w in weights.items())


def nested_terms(weights: Mapping[str, Weight]) -> tuple[GuidanceTerm, ...]:
    """``x̂_∅ + Σ_k w_k(t)·(x̂_{c_1..c_k} − x̂_{c_1..c_{k-1}})`` in the mapping's order."""
    names = list(weights)
    return tuple(
        GuidanceTerm(frozenset(names[: k + 1]), frozenset(names[:k]), weights[name]) for k, name in enumerate(names)
    )


#: The ways several conditions' weights become guidance terms, by name (the ``guidance_form=`` of generation).
GUIDANCE_FORMS: Mapping[str, Callable[[Mapping[str, Weight]], tuple[GuidanceTerm, ...]]] = MappingProxyType(
    {"nested": nested_terms, "independent": compositional_terms}
)
#: The form generation uses for text + control: chosen by measurement on the synthetic S2G and M2D tasks
#: (benchmarks/RESULTS.md, "Text+control guidance form").
DEFAULT_GUIDANCE_FORM = "nested"


def guidance_terms(weights: Mapping[str, Weight], form: str) -> tuple[GuidanceTerm, ...]:
    """The terms of ``form`` (a :data:`GUIDANCE_FORMS` name) for ``weights`` in their order."""
    if form not in GUIDANCE_FORMS:
        raise ConfigError(f"unknown guidance form {form!r}; expected one of {', '.join(GUIDANCE_FORMS)}")
    return GUIDANCE_FORMS[form](weights)


def condition_dropout(
    batch_size: int,
    p: float = 0.1,
    *,
    generator: torch.Generator | None = None,
    device: torch.device | str | None = None,
) -> Tensor:
    """Training-time keep mask ``(batch_size,)`` bool: True where the condition is **kept**, False
    (probability ``p``) where it is dropped, so the model learns the null condition for guidance."""
    if not 0.0 <= p <= 1.0:
        raise ConfigError(f"condition dropout probability must be in [0, 1], got {p!r}")
    return torch.rand(batch_size, generator=generator, device=device) >= p


def tile_rows(x: Tensor, rows: int) -> Tensor:
    """Repeat a per-sample tensor ``(B, ...)`` set-major to ``rows = K·B`` rows, as guidance stacks ``x_t``.

    A :class:`ConditionedModel` closing over per-sample conditions (text tokens, masks, audio
    features) uses this to match the stacked batch it receives.
    """
    if rows % x.shape[0]:
        raise ValueError(f"cannot tile a batch of {x.shape[0]} to {rows} rows")
    return x.repeat(rows // x.shape[0], *([1] * (x.dim() - 1)))


class ClassifierFreeGuidance:
    """A :class:`~motioncraft.diffusion.sampling.Denoiser` that applies guidance to a :class:`ConditionedModel`.

    ``weights`` is either ``{condition: weight}`` (compositional form) or explicit
    :class:`GuidanceTerm` s. A condition that appears in no term is left to the model (it is not in
    ``active``), e.g. always on. ``max_batch`` caps the rows of one model call (``None``: a single
    call with all condition sets stacked).
    """

    def __init__(
        self,
        model: ConditionedModel,
        weights: Mapping[str, Weight] | Sequence[GuidanceTerm],
        *,
        max_batch: int | None = None,
    ) -> None:
        terms = compositional_terms(weights) if isinstance(weights, Mapping) else tuple(weights)
        if not terms:
            raise ConfigError("classifier-free guidance needs at least one condition weight")
        for term in terms:
            if not isinstance(term, GuidanceTerm):
                raise ConfigError(f"guidance terms must be GuidanceTerm objects, got {term!r}")
            if not callable(term.weight) and not isinstance(term.weight, int | float):
                raise ConfigError(f"guidance weight must be a number or a schedule w(t), got {term.weight!r}")
        if max_batch is not None and max_batch < 1:
            raise ConfigError(f"max_batch must be a positive integer, got {max_batch!r}")
        self.model = model
        self.terms = terms
        self.max_batch = max_batch
        self.conditions = tuple(sorted(set().union(*(t.on | t.off for t in terms))))
        # x̂ = Σ_s c_s(t) x̂_s: each set's coefficient is +w for "on", −w for "off", +1 for ∅
        contributions: dict[ConditionSet, list[tuple[float, Weight]]] = {frozenset(): [(1.0, 1.0)]}
        for term in terms:
            contributions.setdefault(term.on, []).append((1.0, term.weight))
            contributions.setdefault(term.off, []).append((-1.0, term.weight))
        self._sets = {s: c for s, c in contributions.items() if not _structurally_zero(c)}

    @property
    def condition_sets(self) -> tuple[ConditionSet, ...]:
        """The condition sets one guided prediction evaluates (those with a non-zero coefficient)."""
        return tuple(self._sets)

    def __call__(self, x_t: Tensor, t: Tensor) -> Tensor:
        sets = list(self._sets)
        batch = x_t.shape[0]
        per_call = len(sets) if self.max_batch is None else max(1, self.max_batch // batch)
        outputs: list[Tensor] = []
        for start in range(0, len(sets), per_call):
            chunk = sets[start : start + per_call]
            active = {
                name: torch.tensor([name in s for s in chunk], device=x_t.device).repeat_interleave(batch)
                for name in self.conditions
            }
            out = self.model(tile_rows(x_t, len(chunk) * batch), tile_rows(t, len(chunk) * batch), active)
            if out.shape[0] != len(chunk) * batch or out.shape[1:] != x_t.shape[1:]:
                raise ValueError(
                    f"the model returned shape {tuple(out.shape)} for a stacked input of {len(chunk) * batch} rows"
                )
            outputs.extend(out.chunk(len(chunk)))
        result = torch.zeros_like(outputs[0])
        for s, out in zip(sets, outputs, strict=True):
            result = result + self._coefficient(self._sets[s], t, out) * out
        return result

    @staticmethod
    def _coefficient(contributions: list[tuple[float, Weight]], t: Tensor, like: Tensor) -> Tensor:
        total = torch.zeros(like.shape[0], dtype=torch.float32, device=like.device)
        for sign, weight in contributions:
            w = weight(t) if callable(weight) else weight
            total = total + sign * torch.as_tensor(w, dtype=torch.float32, device=like.device)
        return total.to(like.dtype).reshape(-1, *([1] * (like.dim() - 1)))


def _structurally_zero(contributions: list[tuple[float, Weight]]) -> bool:
    """True when the coefficient is 0 whatever ``t`` (constant weights summing to 0): skip that pass."""
    if any(callable(w) for _, w in contributions):
        return False
    return sum(sign * float(w) for sign, w in contributions if not callable(w)) == 0.0
