"""MC-Bench evaluation runs: generate over a test split, score every metric of the task, repeat, aggregate.

:func:`evaluate` follows the protocol of docs/design.md §8:

* the test items are the split's clips (T2M: each sequence's first ``max_frames`` frames, the evaluation crop
  of :class:`~motioncraft.data.windows.TextMotionWindows`) or, for a modality's task, the fixed windows of its
  spec (window / stride, cut by its dataset adapter; :mod:`motioncraft.evaluation.tasks`), in storage order,
  optionally the first ``max_samples``;
* every repeat generates one motion per item with the item's length, caption and condition features
  (T2M: ``generate_batch``, ``batch_size`` prompts in one sampler call) and scores it against the real items
  (:mod:`motioncraft.evaluation.scoring`):

  - T2M: R-Precision top-1/2/3 in batches of 32, FID on evaluator embeddings, Diversity of the evaluator
    embeddings, MM-Dist;
  - a modality's task: the generic metrics its spec names (FID_H, FID_B of
    :mod:`motioncraft.evaluation.features`, Face L2, Beat Alignment against the beats its beat reader finds in
    the condition, Diversity of the FID_B features) and its plugin metrics;

* every task also gets the motion-sanity metrics of :mod:`motioncraft.evaluation.sanity` (root travel, step and
  jitter, body angular speed, jerk, foot skating, ground penetration, motion energy against the ground truth;
  T2M: root travel per action against the ground truth), which need no evaluator; ``sanity_only`` scores only
  those;
* the ground-truth row scores the real items themselves the same way (FID of a set against itself is 0);
* each figure is the mean over repeats with the half-width of its 95% confidence interval from Student's t
  distribution (``n - 1`` degrees of freedom), and comes with the sample counts behind it.

Seeds: repeat ``r`` uses ``seed + r`` for the R-Precision shuffle and the Diversity pairs (so the ground-truth
row has an interval too), and generation batch ``b`` of that repeat is seeded from ``SeedSequence((seed + r, b))``.
Generated motions are scored as generated: nothing (jaw, face, betas) is replaced with ground truth; values
the ground truth lacks (``present`` False) are masked for both sides, and FID_H counts only items whose ground
truth has hands.
"""

from __future__ import annotations

import platform
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import torch
from torch import Tensor

from motioncraft.diffusion.guidance import DEFAULT_GUIDANCE_FORM, GUIDANCE_FORMS
from motioncraft.errors import ConfigError
from motioncraft.evaluation.sanity import SanityRun, SanityScores, sanity_metrics
from motioncraft.evaluation.scoring import (
    BANKS,
    CONFIDENCE,
    R_PRECISION_BATCH,
    Bank,
    PairedScores,
    score_row,
    summarize,
)
from motioncraft.evaluation.tasks import METRICS, TASKS, MetricInfo, TaskSpec, resolve_task
from motioncraft.motion.layout import FPS, FRAME_DIM

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.data.store import MotionStore
    from motioncraft.evaluation.evaluator import TextMotionEvaluator
    from motioncraft.generation.pipeline import MotionCraft
    from motioncraft.plugins.registry import Registry

__all__ = [
    "CONFIDENCE",
    "FORMAT",
    "METRICS",
    "TASKS",
    "EvalSettings",
    "MetricInfo",
    "PipelineGenerator",
    "SampleGenerator",
    "TaskSpec",
    "SKIP_REASONS",
    "batch_seed",
    "describe_skipped",
    "evaluate",
    "library_versions",
    "summarize",
]

FORMAT = "motioncraft.eval-results"
FORMAT_VERSION = 1

#: why test items were left out (keys of ``results["skipped"]``), in words
SKIP_REASONS: Mapping[str, str] = MappingProxyType(
    {
        "too_short": "shorter than min_frames / the window",
        "missing_modality": "without the task's condition features",
        "no_caption": "without a caption",
        "beyond_max_samples": "beyond max_samples",
    }
)

Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class EvalSettings:
    """The protocol of one evaluation run (defaults: the paper's)."""

    #: ``t2m`` or the task name an installed modality's spec declares (an alias of it), used when
    #: ``modality`` is None
    task: str = "t2m"
    #: score the task of this installed modality (its spec's metrics, windows and beat reader)
    modality: str | None = None
    split: str = "test"
    repeats: int = 20
    #: sampler and steps; None: the model's (DDIM-50, or what a distilled model records)
    steps: int | None = None
    sampler: str | None = None
    #: generation precision: "fp32" or "bf16" (bfloat16 autocast)
    precision: str = "fp32"
    #: how text and a control signal are guided together: "nested" or "independent" (modality tasks)
    guidance_form: str = DEFAULT_GUIDANCE_FORM
    #: constant guidance weights by condition (``{"text": 2.5}``), as ``generate(guidance=...)``; None: the model's
    #: (text: the authors' schedule ``1 + 6.5·t/T``; a branch: its plugin's weight)
    guidance: Mapping[str, float] | None = None
    seed: int = 0
    #: generation batch size (T2M prompts per sampler call)
    batch_size: int = 32
    max_samples: int | None = None
    #: T2M clips: at least ``min_frames``, scored on their first ``max_frames`` (HumanML3D: 40..196)
    min_frames: int = 40
    max_frames: int = 196
    #: modality tasks' windows; None = the modality spec's ``window`` / ``stride``
    window: int | None = None
    stride: int | None = None
    diversity_pairs: int = 300
    #: the generated row's name in the tables
    label: str = "MotionCraft"
    #: modality tasks: generate from the items' captions only, without the task's control branch (the reference
    #: row that a branch's effect is measured against)
    text_only: bool = False
    #: score only the motion-sanity metrics (no evaluator, no FID / R-Precision / beat alignment)
    sanity_only: bool = False
    #: cleanups applied to every generated motion before scoring (:data:`motioncraft.motion.cleanup.CLEANUPS`
    #: names; empty: the sampled motion as it is)
    cleanup: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for name in ("task", "modality"):
            value = getattr(self, name)
            if (value is not None or name == "task") and (not isinstance(value, str) or not value.strip()):
                raise ConfigError(f"{name} must be a name, got {value!r}")
        for name in ("repeats", "batch_size", "min_frames", "max_frames", "diversity_pairs"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"{name} must be a positive integer, got {value!r}")
        for name in ("steps", "max_samples", "window", "stride"):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
                raise ConfigError(f"{name} must be a positive integer or None, got {value!r}")
        if self.precision not in ("fp32", "bf16"):
            raise ConfigError(f"precision must be fp32 or bf16, got {self.precision!r}")
        if self.guidance_form not in GUIDANCE_FORMS:
            raise ConfigError(f"guidance_form must be one of {', '.join(GUIDANCE_FORMS)}, got {self.guidance_form!r}")
        if self.min_frames > self.max_frames:
            raise ConfigError(f"min_frames {self.min_frames} is larger than max_frames {self.max_frames}")
        if not self.label.strip():
            raise ConfigError("the row label must not be empty")
        for name in ("text_only", "sanity_only"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name} must be true or false, got {getattr(self, name)!r}")
        if self.guidance is not None:
            if not isinstance(self.guidance, Mapping) or not all(
                isinstance(k, str) and not isinstance(v, bool) and isinstance(v, int | float)
                for k, v in self.guidance.items()
            ):
                raise ConfigError(f"guidance must map condition names to weights, got {self.guidance!r}")
            object.__setattr__(self, "guidance", {k: float(v) for k, v in sorted(self.guidance.items())} or None)
        from motioncraft.motion.cleanup import cleanup_names

        object.__setattr__(self, "cleanup", cleanup_names(self.cleanup))

    def resolve(self, registry: Registry | None = None) -> TaskSpec:
        """The task as scored (from ``registry``, default: the installed plugins); with ``sanity_only``, without
        its metric columns, feature banks and evaluator."""
        from motioncraft.plugins.registry import Registry

        spec = resolve_task(self.task, self.modality, registry if registry is not None else Registry.discover())
        if self.sanity_only:
            return replace(spec, metrics=(), banks=(), needs_evaluator=False, plugin_metrics={})
        return spec


# ------------------------------------------------------------------------------------------------ generators
class SampleGenerator(Protocol):
    """Makes one raw ``(F_i, 322)`` motion per item of a collated test batch.

    ``batch`` is :func:`motioncraft.data.windows.collate`'s dict (``caption``, ``num_frames``, ``cond``,
    ``cond_mask``, ...) plus ``rate`` ``{modality: feature rate}``; ``seed`` seeds the whole batch.
    """

    def __call__(self, batch: Mapping[str, Any], seed: int) -> list[Tensor]: ...


class PipelineGenerator:
    """:class:`SampleGenerator` over a :class:`~motioncraft.generation.pipeline.MotionCraft`.

    Text-only batches are one ``generate_batch`` call; conditioned items are generated one by one (the pipeline
    takes one set of condition features per call) with per-item seeds drawn from the batch seed.
    """

    def __init__(
        self,
        pipeline: MotionCraft,
        *,
        steps: int | None = None,
        sampler: str | None = None,
        guidance: Any = None,
        precision: str = "fp32",
        text_only: bool = False,
        guidance_form: str | None = None,
        cleanup: Sequence[str] = (),
    ) -> None:
        self.pipeline = pipeline
        sampler, steps = pipeline.resolve_sampling(sampler, steps)
        self.steps, self.sampler, self.guidance, self.precision = int(steps), sampler, guidance, precision
        self.text_only = bool(text_only)
        self.guidance_form = guidance_form
        self.cleanup = tuple(cleanup)

    @property
    def modalities(self) -> tuple[str, ...]:
        return tuple(self.pipeline.branches)

    def info(self) -> dict[str, Any]:
        return dict(self.pipeline.sources)

    def __call__(self, batch: Mapping[str, Any], seed: int) -> list[Tensor]:
        from motioncraft.generation.conditions import Condition

        lengths = [int(n) for n in batch["num_frames"]]
        captions = [c if c and c.strip() else None for c in batch["caption"]]
        options: dict[str, Any] = {
            "steps": self.steps,
            "sampler": self.sampler,
            "guidance": self.guidance,
            "precision": self.precision,
            "guidance_form": self.guidance_form,
            "cleanup": self.cleanup or None,
        }
        if self.text_only or not batch["cond"]:
            motions = self.pipeline.generate_batch(captions, seconds=[n / FPS for n in lengths], seed=seed, **options)
            return [m.data for m in motions]
        item_seeds = np.random.SeedSequence(seed).generate_state(len(lengths))
        out = []
        for i, n in enumerate(lengths):  # one call per item: the pipeline takes one condition per modality
            conds = {
                m: Condition.from_features(m, feats[i][batch["cond_mask"][m][i]], batch["rate"][m])
                for m, feats in batch["cond"].items()
            }
            motion = self.pipeline.generate(
                text=captions[i], seconds=n / FPS, seed=int(item_seeds[i]), conditions=conds, **options
            )
            out.append(motion.data)
        return out


def batch_seed(seed: int, index: int) -> int:
    """The generation seed of batch ``index`` of a repeat seeded ``seed`` (independent streams per batch)."""
    return int(np.random.SeedSequence((int(seed), int(index))).generate_state(1)[0])


# ------------------------------------------------------------------------------------------------ test items
def _test_windows(store: MotionStore, settings: EvalSettings, spec: TaskSpec) -> tuple[Any, list[int], dict[str, int]]:
    """``(windows dataset of RAW values, item indices to score, skipped counts)``."""
    from motioncraft.data.windows import TextMotionWindows, modality_windows

    if spec.modality is None:
        windows: Any = TextMotionWindows(
            store, settings.split, settings.min_frames, settings.max_frames, train=False, normalize=False
        )
        keep = [i for i, s in enumerate(windows.sequences) if s.captions]
        skipped = {**windows.skipped, "no_caption": len(windows) - len(keep)}
    else:
        windows = modality_windows(
            store,
            settings.split,
            spec.modality,
            settings.window or spec.window or 1,
            settings.stride or spec.stride or 1,
            adapter=spec.dataset,
            train=False,
            normalize=False,
        )
        keep, skipped = list(range(len(windows))), dict(windows.skipped)
    available = len(keep)
    if settings.max_samples is not None:
        keep = keep[: settings.max_samples]
    skipped = {k: int(v) for k, v in skipped.items() if v}
    if settings.max_samples is not None and available > len(keep):
        skipped["beyond_max_samples"] = available - len(keep)
    _check_size(store, settings, spec, len(keep), skipped)
    return windows, keep, skipped


def _check_size(
    store: MotionStore, settings: EvalSettings, spec: TaskSpec, count: int, skipped: Mapping[str, int]
) -> None:
    need = R_PRECISION_BATCH if "top1" in spec.metrics else 2
    if count >= need:
        return
    what = "clips" if spec.modality is None else "windows"
    left_out = f" (left out: {describe_skipped(skipped)})" if skipped else ""
    reason = (
        f"R-Precision ranks within batches of {R_PRECISION_BATCH}"
        if need == R_PRECISION_BATCH
        else "FID and Diversity need at least 2 samples"
    )
    raise ConfigError(
        f"split {settings.split!r} of dataset {store.name!r} gives {count} usable {what} for {spec.name}{left_out}, "
        f"but {reason}: evaluate at least {need} samples (a bigger split, or a larger --max-samples)",
        path=store.path,
    )


def describe_skipped(skipped: Mapping[str, int]) -> str:
    """``"3 shorter than min_frames / the window, 1 without a caption"``."""
    return ", ".join(f"{count} {SKIP_REASONS.get(key, key)}" for key, count in skipped.items())


@dataclass
class _Row:
    label: str
    kind: str
    values: list[dict[str, float | None]] = field(default_factory=list)
    counts: dict[str, dict[str, int]] = field(default_factory=dict)

    def add(self, values: dict[str, float | None], counts: dict[str, dict[str, int]]) -> None:
        self.values.append(values)
        for key, c in counts.items():
            self.counts.setdefault(key, c)

    def to_json(self, metrics: Sequence[str]) -> dict[str, Any]:
        return {
            "label": self.label,
            "kind": self.kind,
            "metrics": {k: summarize([v.get(k) for v in self.values]) for k in metrics},
            "counts": {k: self.counts.get(k, {}) for k in metrics},
        }


# ------------------------------------------------------------------------------------------------ the run
def evaluate(
    generator: SampleGenerator | MotionCraft,
    data: MotionStore | str | Path,
    settings: EvalSettings | None = None,
    *,
    evaluator: TextMotionEvaluator | str | Path | None = None,
    progress: Progress | None = None,
    model_info: Mapping[str, Any] | None = None,
    device: str | torch.device | None = None,
    registry: Registry | None = None,
) -> dict[str, Any]:
    """Run the MC-Bench protocol of ``settings.modality`` / ``settings.task`` and return the results (what ``results.json`` holds).

    ``generator`` is a loaded :class:`~motioncraft.generation.pipeline.MotionCraft` (wrapped in
    :class:`PipelineGenerator` with ``settings.steps``/``sampler``) or any :class:`SampleGenerator`.
    ``evaluator`` (T2M) is a loaded evaluator or its folder, loaded with the dataset check of
    :func:`~motioncraft.evaluation.evaluator.load_evaluator`. ``progress(done, total)`` counts scored items.
    A modality's task comes from its spec in ``registry`` (default: the installed plugins).
    """
    from motioncraft.data.store import MotionStore
    from motioncraft.data.windows import collate
    from motioncraft.evaluation.evaluator import dataset_id

    settings = settings or EvalSettings()
    spec = settings.resolve(registry)
    store = data if isinstance(data, MotionStore) else MotionStore.open(data)
    generator, info = _as_generator(generator, settings, model_info)
    if isinstance(generator, PipelineGenerator):  # record what ran, not "the model's default"
        guidance = generator.guidance
        if isinstance(guidance, int | float) and not isinstance(guidance, bool):
            guidance = {"text": float(guidance)}
        settings = replace(settings, steps=generator.steps, sampler=generator.sampler, guidance=guidance)
        unknown = sorted(set(settings.guidance or {}) - {"text", *generator.modalities})
        if unknown:  # before the evaluator and the real motions are loaded
            known = ", ".join(["text", *generator.modalities])
            raise ConfigError(f"unknown guidance condition(s) {', '.join(unknown)}; this model has: {known}")
    if settings.text_only and spec.modality is None:
        raise ConfigError(f"text_only is for the tasks of a control modality (--modality NAME), not {spec.name}")
    if settings.text_only and spec.modality in getattr(generator, "modalities", ()):
        raise ConfigError(f"text_only was asked for but the generator uses its {spec.modality} branch")
    if settings.text_only:
        info = {**info, "conditioning": f"captions only, no {spec.modality} branch"}
    elif spec.modality is not None and spec.modality not in getattr(generator, "modalities", (spec.modality,)):
        have = ", ".join(getattr(generator, "modalities", ())) or "none"
        raise ConfigError(
            f"task {spec.name} generates from {spec.modality} but no {spec.modality} control branch is loaded "
            f"(loaded: {have}); pass the branch trained with the {spec.modality} plugin (--branch DIR)"
        )
    windows, items, skipped = _test_windows(store, settings, spec)
    notes: list[str] = []
    eval_model = _evaluator(evaluator, store, generator, device) if spec.needs_evaluator else None
    if evaluator is not None and not spec.needs_evaluator:
        notes.append(f"the text-motion evaluator is not used by the {spec.name} metrics")
    rates = {m: float(modality.rate) for m, modality in store.modalities.items()}
    batches = [items[i : i + settings.batch_size] for i in range(0, len(items), settings.batch_size)]
    total, done = len(items) * (settings.repeats + 1), 0

    def load(batch: Sequence[int]) -> dict[str, Any]:
        return {**collate([windows[i] for i in batch]), "rate": rates}

    def tick(n: int) -> None:
        nonlocal done
        done += n
        if progress is not None:
            progress(done, total)

    sanity = SanityRun(
        sanity_metrics(spec.modality),
        (load(b) for b in batches),
        sequences=windows.sequences if spec.modality is None else None,
    )
    real_bank, real_paired = _scoring_pass(spec, batches, load, eval_model, tick, sanity=sanity.real)
    gt_sanity = sanity.row(sanity.real)
    gt, model_row = _Row("GT", "real"), _Row(settings.label, "generated")
    for r in range(settings.repeats):
        seed = settings.seed + r
        scores = sanity.scores()
        bank, paired = _scoring_pass(
            spec, batches, load, eval_model, tick, generator=generator, seed=seed, sanity=scores
        )
        values, counts, row_notes = score_row(
            spec, real_bank, {**real_bank, **bank}, paired, seed, settings.diversity_pairs
        )
        sanity_values, sanity_counts, sanity_notes = sanity.row(scores)
        model_row.add({**values, **sanity_values}, {**counts, **sanity_counts})
        gt_values, gt_counts, gt_notes = score_row(
            spec, real_bank, real_bank, real_paired, seed, settings.diversity_pairs
        )
        gt.add({**gt_values, **gt_sanity[0]}, {**gt_counts, **gt_sanity[1]})
        new = row_notes + sanity_notes + gt_notes + gt_sanity[2]
        notes += [n for n in dict.fromkeys(new) if n not in notes]
    columns = (*spec.metrics, *sanity.keys)
    plugin_columns = {key: asdict(spec.info(key)) for key in spec.plugin_metrics}

    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "task": spec.name,
        "title": spec.title,
        "metrics": list(spec.metrics),
        "dataset": {**dataset_id(store).to_json(), "path": str(store.path), "split": settings.split},
        "num_samples": len(items),
        "skipped": skipped,
        "evaluator": None
        if eval_model is None
        else {"checksum": eval_model.checksum, "describe": eval_model.describe()},
        "model": dict(info),
        "protocol": {
            **{k: v for k, v in asdict(settings).items() if k != "label"},
            "task": spec.name,
            "modality": spec.modality,
            **_window_protocol(windows, spec),
            "r_precision_batch": R_PRECISION_BATCH,
            "seeds": f"repeat r uses seed {settings.seed} + r",
            "confidence": f"{round(CONFIDENCE * 100)}% interval half-width, Student's t over repeats",
        },
        **({"metric_info": plugin_columns} if plugin_columns else {}),  # how report tables show plugin metrics
        "rows": [gt.to_json(columns), model_row.to_json(columns)],
        "sanity": sanity.to_json(summarize),
        "notes": notes,
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "versions": library_versions(),
    }


@torch.no_grad()
def _scoring_pass(
    spec: TaskSpec,
    batches: Sequence[Sequence[int]],
    load: Callable[[Sequence[int]], dict[str, Any]],
    evaluator: TextMotionEvaluator | None,
    tick: Callable[[int], None],
    *,
    generator: SampleGenerator | None = None,
    seed: int = 0,
    sanity: SanityScores | None = None,
) -> tuple[Bank, PairedScores]:
    """One pass over the test items: the feature banks and paired scores of the real motions (no ``generator``)
    or of one repeat's generated motions (their text bank is the real captions', so it is not recomputed);
    ``sanity`` accumulates the motion-sanity metrics of the same motions."""
    names = [n for n in spec.banks if generator is None or n != "text"]
    banks: dict[str, list[Tensor]] = {name: [] for name in names}
    paired = PairedScores(spec, real=generator is None)
    for b, idx in enumerate(batches):
        batch = load(idx)
        motion = batch["motion"] if generator is None else _stack(generator(batch, batch_seed(seed, b)), batch)
        for name in names:
            banks[name].append(BANKS[name](evaluator, batch, motion))
        paired.update(batch, motion)
        if sanity is not None:
            sanity.update(batch, motion)
        tick(len(idx))
    return {k: torch.cat(v) for k, v in banks.items()}, paired


def _as_generator(
    generator: Any, settings: EvalSettings, model_info: Mapping[str, Any] | None
) -> tuple[SampleGenerator, dict[str, Any]]:
    from motioncraft.generation.pipeline import MotionCraft

    if isinstance(generator, MotionCraft):
        generator = PipelineGenerator(
            generator,
            steps=settings.steps,
            sampler=settings.sampler,
            precision=settings.precision,
            text_only=settings.text_only,
            guidance=settings.guidance,
            guidance_form=settings.guidance_form,
            cleanup=settings.cleanup,
        )
    info = dict(model_info) if model_info is not None else dict(getattr(generator, "info", dict)())
    return generator, info


def _evaluator(evaluator: Any, store: MotionStore, generator: Any, device: Any) -> TextMotionEvaluator:
    from motioncraft.evaluation.evaluator import load_evaluator, read_evaluator_config

    if evaluator is None:
        raise ConfigError(
            "the T2M metrics (R-Precision, FID, Diversity, MM-Dist) need a text-motion evaluator: pass --evaluator DIR "
            "(train one with 'motioncraft fit --recipe eval/synth'), or score only the motion-sanity metrics "
            "(--sanity-only)"
        )
    if not isinstance(evaluator, str | Path):
        return evaluator.eval()
    _, config = read_evaluator_config(evaluator)
    backend = _shared_backend(generator, config.get("model", {}).get("text_backend"))
    target = device if device is not None else _generator_device(generator)
    return load_evaluator(evaluator, dataset=store, text_backend=backend, device=target)


def _shared_backend(generator: Any, spec: Any) -> Any:
    """The generator's frozen text backend when the evaluator was built with the same one (loaded once)."""
    pipeline = getattr(generator, "pipeline", None)
    backend = getattr(getattr(getattr(pipeline, "model", None), "text_encoder", None), "backend", None)
    return backend if backend is not None and backend.spec() == spec else None


def _generator_device(generator: Any) -> torch.device:
    pipeline = getattr(generator, "pipeline", None)
    return pipeline.device if pipeline is not None else torch.device("cpu")


def _stack(motions: Sequence[Tensor], batch: Mapping[str, Any]) -> Tensor:
    """Generated ``(F_i, 322)`` motions → ``(B, F, 322)`` padded like the ground-truth batch (lengths must match)."""
    lengths = [int(n) for n in batch["num_frames"]]
    if len(motions) != len(lengths):
        raise ConfigError(f"the generator returned {len(motions)} motions for a batch of {len(lengths)}")
    out = torch.zeros(len(lengths), batch["frame_mask"].shape[1], FRAME_DIM)
    for i, (m, n) in enumerate(zip(motions, lengths, strict=True)):  # one copy per item
        if tuple(m.shape) != (n, FRAME_DIM):
            raise ConfigError(f"the generator returned a {tuple(m.shape)} motion for item {i}, expected ({n}, 322)")
        out[i, :n] = m.detach().float().cpu()
    if not torch.isfinite(out).all():
        raise ConfigError("the generator returned non-finite values")
    return out


def _window_protocol(windows: Any, spec: TaskSpec) -> dict[str, Any]:
    if spec.modality is None:
        return {"window": None, "stride": None}
    return {"window": int(windows.window), "stride": int(windows.stride)}


def library_versions() -> dict[str, str]:
    """Versions of the libraries behind a result (reported with it)."""
    from motioncraft import __version__

    return {
        "motioncraft": __version__,
        "torch": torch.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
    }
