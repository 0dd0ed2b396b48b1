"""MC-Bench evaluation runs: generate over a test split, score every metric of the task, repeat, aggregate.

:func:`evaluate` follows the protocol of DESIGN.md §8:

* the test items are the split's clips (T2M: each sequence's first ``max_frames`` frames, the evaluation crop
  of :class:`~motioncraft.data.windows.TextMotionWindows`) or fixed windows (S2G 64/64, M2D 120/30,
  :class:`~motioncraft.data.windows.FixedWindows`), in storage order, optionally the first ``max_samples``;
* every repeat generates one motion per item with the item's length, caption and condition features
  (T2M: ``generate_batch``, ``batch_size`` prompts in one sampler call) and scores it against the real items:

  - T2M: R-Precision top-1/2/3 in batches of 32, FID on evaluator embeddings, Diversity of the evaluator
    embeddings, MM-Dist;
  - S2G: FID_H, FID_B (:mod:`motioncraft.evaluation.features`), Face L2, Beat Alignment against the speech
    onsets, Diversity of the FID_B features;
  - M2D: FID_H, FID_B, Diversity, and the Beat Alignment against the music beats (AIST++'s dance metric);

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

import math
import platform
import warnings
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
from motioncraft.evaluation.features import FEATURE_SETS, body_features, hand_features
from motioncraft.evaluation.metrics import (
    BeatAlignmentScore,
    Diversity,
    FaceL2,
    FrechetDistance,
    MultimodalDistance,
    RPrecision,
    beats_from_music_features,
)
from motioncraft.evaluation.sanity import SanityRun, SanityScores, sanity_metrics
from motioncraft.motion.layout import FPS, FRAME_DIM, SLICES

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.data.store import MotionStore
    from motioncraft.evaluation.evaluator import TextMotionEvaluator
    from motioncraft.generation.pipeline import MotionCraft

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
#: confidence level of the reported intervals
CONFIDENCE = 0.95
#: R-Precision ranks a caption's motion among this many (Guo et al. 2022)
R_PRECISION_BATCH = 32
#: the onset-strength column of the speech plugin's features (``motioncraft_speech.features.ONSET``)
SPEECH_ONSET_CHANNEL = 1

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
Bank = dict[str, Tensor]


# ------------------------------------------------------------------------------------------------ tables
@dataclass(frozen=True)
class MetricInfo:
    """How a metric is shown: column label, optional group (``R Precision``) and direction."""

    label: str
    higher_is_better: bool
    group: str | None = None

    @property
    def arrow(self) -> str:
        return "↑" if self.higher_is_better else "↓"


#: Every metric the runner reports, by key (results.json uses the keys, tables the labels).
METRICS: Mapping[str, MetricInfo] = MappingProxyType(
    {
        "top1": MetricInfo("Top-1", True, "R Precision"),
        "top2": MetricInfo("Top-2", True, "R Precision"),
        "top3": MetricInfo("Top-3", True, "R Precision"),
        "fid": MetricInfo("FID", False),
        "fid_h": MetricInfo("FID_H", False),
        "fid_b": MetricInfo("FID_B", False),
        "face_l2": MetricInfo("Face L2", False),
        "beat_align": MetricInfo("Beat Align Score", True),
        "diversity": MetricInfo("Div", True),
        "mm_dist": MetricInfo("MM Dist", False),
    }
)


@dataclass(frozen=True)
class TaskSpec:
    """One MC-Bench task: its condition modality, test windows, metric columns (paper order) and feature banks."""

    name: str
    title: str
    #: the condition modality the generator needs (None: text only)
    modality: str | None
    #: column order of the paper's table
    metrics: tuple[str, ...]
    #: per-item features computed for real and generated motions (see :data:`BANKS`)
    banks: tuple[str, ...]
    #: the bank Diversity is measured in ("motion": evaluator embeddings; "body": standardised FID_B features)
    diversity_space: str
    #: the R-Precision / MM-Dist / FID-on-embeddings metrics need the text–motion evaluator
    needs_evaluator: bool


TASKS: Mapping[str, TaskSpec] = MappingProxyType(
    {
        "t2m": TaskSpec(
            name="t2m",
            title="Text-to-Motion",
            modality=None,
            metrics=("top1", "top2", "top3", "fid", "diversity", "mm_dist"),
            banks=("text", "motion"),
            diversity_space="motion",
            needs_evaluator=True,
        ),
        "s2g": TaskSpec(
            name="s2g",
            title="Speech-to-Gesture",
            modality="speech",
            metrics=("fid_h", "fid_b", "face_l2", "beat_align", "diversity"),
            banks=("body", "hands"),
            diversity_space="body",
            needs_evaluator=False,
        ),
        "m2d": TaskSpec(
            name="m2d",
            title="Music-to-Dance",
            modality="music",
            metrics=("fid_h", "fid_b", "diversity", "beat_align"),  # + Beat Align, AIST++'s dance metric
            banks=("body", "hands"),
            diversity_space="body",
            needs_evaluator=False,
        ),
    }
)


@dataclass(frozen=True)
class EvalSettings:
    """The protocol of one evaluation run (defaults: the paper's)."""

    task: str = "t2m"
    split: str = "test"
    repeats: int = 20
    steps: int = 50
    sampler: str = "ddim"
    #: generation precision: "fp32" or "bf16" (bfloat16 autocast)
    precision: str = "fp32"
    #: how text and a control signal are guided together: "nested" or "independent" (S2G/M2D)
    guidance_form: str = DEFAULT_GUIDANCE_FORM
    seed: int = 0
    #: generation batch size (T2M prompts per sampler call)
    batch_size: int = 32
    max_samples: int | None = None
    #: T2M clips: at least ``min_frames``, scored on their first ``max_frames`` (HumanML3D: 40..196)
    min_frames: int = 40
    max_frames: int = 196
    #: S2G/M2D windows; None = the task's default (speech 64/64, music 120/30)
    window: int | None = None
    stride: int | None = None
    diversity_pairs: int = 300
    #: the generated row's name in the tables
    label: str = "MotionCraft"
    #: S2G/M2D: generate from the items' captions only, without the task's control branch (the reference
    #: row that a branch's effect is measured against)
    text_only: bool = False
    #: score only the motion-sanity metrics (no evaluator, no FID / R-Precision / beat alignment)
    sanity_only: bool = False

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            raise ConfigError(f"unknown task {self.task!r}; expected one of {', '.join(TASKS)}")
        for name in ("repeats", "steps", "batch_size", "min_frames", "max_frames", "diversity_pairs"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"{name} must be a positive integer, got {value!r}")
        for name in ("max_samples", "window", "stride"):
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

    @property
    def spec(self) -> TaskSpec:
        """The task as scored: with ``sanity_only``, without its metric columns, feature banks and evaluator."""
        spec = TASKS[self.task]
        if self.sanity_only:
            return replace(spec, metrics=(), banks=(), needs_evaluator=False)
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
        steps: int = 50,
        sampler: str = "ddim",
        guidance: Any = None,
        precision: str = "fp32",
        text_only: bool = False,
        guidance_form: str | None = None,
    ) -> None:
        self.pipeline = pipeline
        self.steps, self.sampler, self.guidance, self.precision = int(steps), sampler, guidance, precision
        self.text_only = bool(text_only)
        self.guidance_form = guidance_form

    @property
    def modalities(self) -> tuple[str, ...]:
        return tuple(self.pipeline.branches)

    def info(self) -> dict[str, Any]:
        return dict(self.pipeline.sources)

    def __call__(self, batch: Mapping[str, Any], seed: int) -> list[Tensor]:
        from motioncraft.generation.conditions import Condition

        lengths = [int(n) for n in batch["num_frames"]]
        captions = [c if c and c.strip() else None for c in batch["caption"]]
        options: dict[str, Any] = {"steps": self.steps, "sampler": self.sampler, "guidance": self.guidance,
                                   "precision": self.precision, "guidance_form": self.guidance_form}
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
def _test_windows(store: MotionStore, settings: EvalSettings) -> tuple[Any, list[int], dict[str, int]]:
    """``(windows dataset of RAW values, item indices to score, skipped counts)``."""
    from motioncraft.data.datamodule import TASK_DEFAULTS
    from motioncraft.data.windows import FixedWindows, TextMotionWindows

    spec = settings.spec
    if spec.modality is None:
        windows: TextMotionWindows | FixedWindows = TextMotionWindows(
            store, settings.split, settings.min_frames, settings.max_frames, train=False, normalize=False
        )
        keep = [i for i, s in enumerate(windows.sequences) if s.captions]
        skipped = {**windows.skipped, "no_caption": len(windows) - len(keep)}
    else:
        _, window, stride = TASK_DEFAULTS[spec.name]
        windows = FixedWindows(
            store,
            settings.split,
            spec.modality,
            settings.window or window,
            settings.stride or stride,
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
    _check_size(store, settings, len(keep), skipped)
    return windows, keep, skipped


def _check_size(store: MotionStore, settings: EvalSettings, count: int, skipped: Mapping[str, int]) -> None:
    spec = settings.spec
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


# ------------------------------------------------------------------------------------------------ features
def _text_bank(evaluator: TextMotionEvaluator, batch: Mapping[str, Any], motion: Tensor) -> Tensor:
    return evaluator.encode_text(list(batch["caption"])).float().cpu()


def _motion_bank(evaluator: TextMotionEvaluator, batch: Mapping[str, Any], motion: Tensor) -> Tensor:
    device = evaluator.mean.device
    emb = evaluator.encode_raw_motion(motion.to(device), batch["frame_mask"].to(device), batch["present"].to(device))
    return emb.float().cpu()


def _body_bank(evaluator: Any, batch: Mapping[str, Any], motion: Tensor) -> Tensor:
    return body_features(motion, batch["frame_mask"])


def _hand_bank(evaluator: Any, batch: Mapping[str, Any], motion: Tensor) -> Tensor:
    """FID_H features; rows whose ground truth has no hands are NaN (left out of FID_H and counted)."""
    features = hand_features(motion, batch["frame_mask"])
    has_hands = batch["present"][:, SLICES["pose_hand"]].all(-1)
    return torch.where(has_hands[:, None], features, torch.full_like(features, math.nan))


#: Per-item features ``(B, D)`` of raw motions scored against a ground-truth batch, by bank name:
#: evaluator text / motion embeddings, FID_B body statistics, FID_H finger statistics.
BANKS: Mapping[str, Callable[[Any, Mapping[str, Any], Tensor], Tensor]] = MappingProxyType(
    {"text": _text_bank, "motion": _motion_bank, "body": _body_bank, "hands": _hand_bank}
)


def _speech_beats(cond: Tensor, cond_mask: Tensor, num_frames: int) -> Tensor:
    """Speech beats: the onsets librosa's peak picker finds in the speech plugin's onset-strength channel."""
    import librosa

    hop = 512  # any hop: sr = hop * 30 makes librosa's frame units the features' 30 fps frames
    out = torch.zeros(cond.shape[0], num_frames, dtype=torch.bool)
    for row in range(cond.shape[0]):  # one peak-picking call per window
        envelope = cond[row, cond_mask[row], SPEECH_ONSET_CHANNEL].double().numpy()
        if envelope.size < 3 or not np.any(envelope > 0):
            continue
        frames = librosa.onset.onset_detect(onset_envelope=envelope, sr=round(hop * FPS), hop_length=hop)
        frames = frames[frames < num_frames]
        out[row, torch.as_tensor(frames, dtype=torch.long)] = True
    return out


def _music_beats(cond: Tensor, cond_mask: Tensor, num_frames: int) -> Tensor:
    """Music beats: the beat one-hot channel of the music plugin's features."""
    beats = beats_from_music_features(cond) & cond_mask.bool()
    out = torch.zeros(cond.shape[0], num_frames, dtype=torch.bool)
    width = min(num_frames, beats.shape[1])
    out[:, :width] = beats[:, :width]
    return out


#: How the condition's beats are read, by modality (Beat Alignment Score).
BEAT_SOURCES: Mapping[str, Callable[[Tensor, Tensor, int], Tensor]] = MappingProxyType(
    {"speech": _speech_beats, "music": _music_beats}
)


class _PairedScores:
    """The metrics that compare each generated item with its own ground truth or condition (Face L2, beats)."""

    def __init__(self, spec: TaskSpec, *, real: bool):
        self.spec = spec
        self.face = FaceL2(check_copied=not real) if "face_l2" in spec.metrics else None
        self.beats = BeatAlignmentScore() if "beat_align" in spec.metrics else None

    def update(self, batch: Mapping[str, Any], motion: Tensor) -> None:
        frame_mask = batch["frame_mask"]
        if self.face is not None:
            self.face.update(motion, batch["motion"], batch["present"], frame_mask)
        if self.beats is not None:
            from motioncraft.skeleton import motion_forward_kinematics

            m = self.spec.modality
            assert m is not None  # beat_align is a metric of the tasks with a condition modality only
            beats = BEAT_SOURCES[m](batch["cond"][m], batch["cond_mask"][m], motion.shape[1]) & frame_mask
            positions = motion_forward_kinematics(motion.double(), betas_from_motion=False).positions
            self.beats.update(positions, beats, frame_mask)

    def compute(self) -> tuple[dict[str, float | None], dict[str, dict[str, int]], list[str]]:
        values: dict[str, float | None] = {}
        counts: dict[str, dict[str, int]] = {}
        notes: list[str] = []
        for key, metric, value_key in (("face_l2", self.face, "face_l2"), ("beat_align", self.beats, "beat_align")):
            if metric is None:
                continue
            try:
                out = dict(metric.compute())  # a copy: torchmetrics caches the dict it returns
            except ValueError as exc:  # undefined here (no face data / no beats): reported, not faked
                values[key], counts[key] = None, {}
                notes.append(f"{METRICS[key].label}: {exc}")
                continue
            values[key] = float(out.pop(value_key))
            counts[key] = {k: int(v) for k, v in out.items()}
        return values, counts, notes


# ------------------------------------------------------------------------------------------------ scoring
def _score(
    spec: TaskSpec, real: Bank, row: Bank, paired: _PairedScores, seed: int, settings: EvalSettings
) -> tuple[dict[str, float | None], dict[str, dict[str, int]], list[str]]:
    """Every metric of ``spec`` for one row (the ground truth or one repeat) from its feature banks."""
    values, counts, notes = paired.compute()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if "top1" in spec.metrics:
            rp = RPrecision(top_k=3, batch_size=R_PRECISION_BATCH, seed=seed)
            rp.update(real["text"], row["motion"])
            out = {k: v for k, v in rp.compute().items()}
            shared = {"num_samples": int(out.pop("num_samples")), "num_dropped": int(out.pop("num_dropped"))}
            for k, v in out.items():
                values[k], counts[k] = float(v), dict(shared)
        if "mm_dist" in spec.metrics:
            mm = MultimodalDistance()
            mm.update(real["text"], row["motion"])
            out = mm.compute()
            values["mm_dist"], counts["mm_dist"] = float(out["mm_dist"]), {"num_samples": int(out["num_samples"])}
        for key, bank in (("fid", "motion"), ("fid_b", "body"), ("fid_h", "hands")):
            if key in spec.metrics:
                # evaluator embeddings are compared as they are; kinematic statistics z-scored (mixed units)
                floor = FEATURE_SETS[bank].resolution if bank in FEATURE_SETS else None
                values[key], counts[key], fid_notes = _fid(real[bank], row[bank], floor)
                notes += [f"{METRICS[key].label}: {n}" for n in fid_notes]
        if "diversity" in spec.metrics:
            features = _diversity_space(spec, real, row)
            div = Diversity(num_pairs=settings.diversity_pairs, seed=seed)
            div.update(features)
            out = div.compute()
            values["diversity"] = float(out["diversity"])
            counts["diversity"] = {"num_samples": int(out["num_samples"]), "num_pairs": int(out["num_pairs"])}
    notes += [str(w.message) for w in caught if issubclass(w.category, UserWarning)]
    return values, counts, notes


def _fid(real: Tensor, generated: Tensor, min_std: float | None) -> tuple[float | None, dict[str, int], list[str]]:
    """FID of two banks (rows marked NaN, e.g. items without hands, left out) and its warnings as notes;
    with ``min_std`` both are z-scored by the real set's std floored at it."""
    real, generated = real[~real.isnan().any(-1)], generated[~generated.isnan().any(-1)]
    if real.shape[0] < 2 or generated.shape[0] < 2:
        counts = {"num_real": int(real.shape[0]), "num_generated": int(generated.shape[0])}
        return None, counts, ["undefined: fewer than 2 samples whose ground truth has this part"]
    fid = FrechetDistance(real.shape[1], standardize=min_std is not None, min_std=min_std)
    fid.update(real, real=True)
    fid.update(generated, real=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = fid.compute()
    counts = {"num_real": int(out["num_real"]), "num_generated": int(out["num_generated"])}
    return float(out["fid"]), counts, [str(w.message) for w in caught if issubclass(w.category, UserWarning)]


def _diversity_space(spec: TaskSpec, real: Bank, row: Bank) -> Tensor:
    features = row[spec.diversity_space]
    if spec.diversity_space == "motion":
        return features
    # kinematic statistics have mixed units: one z-score transform, the real set's (as FID's standardize)
    reference = real[spec.diversity_space]
    std = reference.std(0).clamp_min(FEATURE_SETS[spec.diversity_space].resolution)
    return (features - reference.mean(0)) / std


# ------------------------------------------------------------------------------------------------ aggregation
def summarize(values: Sequence[float | None], confidence: float = CONFIDENCE) -> dict[str, Any]:
    """``{mean, std, ci95, n, values}`` over repeats: ``ci95`` is the half-width of the Student-t interval.

    Any undefined repeat (``None``) makes the summary undefined; a single repeat has no interval (``None``).
    """
    from scipy import stats

    vals = [None if v is None else float(v) for v in values]
    n = len(vals)
    if n == 0 or any(v is None or not math.isfinite(v) for v in vals):
        return {"mean": None, "std": None, "ci95": None, "n": n, "values": vals}
    arr = np.asarray(vals, dtype=np.float64)
    mean = float(arr.mean())
    if n < 2:
        return {"mean": mean, "std": None, "ci95": None, "n": n, "values": vals}
    std = float(arr.std(ddof=1))
    half = float(stats.t.ppf(0.5 + confidence / 2.0, df=n - 1) * std / math.sqrt(n))
    return {"mean": mean, "std": std, "ci95": half, "n": n, "values": vals}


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
) -> dict[str, Any]:
    """Run the MC-Bench protocol of ``settings.task`` and return the results (what ``results.json`` holds).

    ``generator`` is a loaded :class:`~motioncraft.generation.pipeline.MotionCraft` (wrapped in
    :class:`PipelineGenerator` with ``settings.steps``/``sampler``) or any :class:`SampleGenerator`.
    ``evaluator`` (T2M) is a loaded evaluator or its folder, loaded with the dataset check of
    :func:`~motioncraft.evaluation.evaluator.load_evaluator`. ``progress(done, total)`` counts scored items.
    """
    from motioncraft.data.store import MotionStore
    from motioncraft.data.windows import collate
    from motioncraft.evaluation.evaluator import dataset_id

    settings = settings or EvalSettings()
    spec = settings.spec
    store = data if isinstance(data, MotionStore) else MotionStore.open(data)
    generator, info = _as_generator(generator, settings, model_info)
    if settings.text_only and spec.modality is None:
        raise ConfigError(f"text_only is for tasks with a control signal (s2g, m2d), not {spec.name}")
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
    windows, items, skipped = _test_windows(store, settings)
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
        values, counts, row_notes = _score(spec, real_bank, {**real_bank, **bank}, paired, seed, settings)
        sanity_values, sanity_counts, sanity_notes = sanity.row(scores)
        model_row.add({**values, **sanity_values}, {**counts, **sanity_counts})
        gt_values, gt_counts, gt_notes = _score(spec, real_bank, real_bank, real_paired, seed, settings)
        gt.add({**gt_values, **gt_sanity[0]}, {**gt_counts, **gt_sanity[1]})
        new = row_notes + sanity_notes + gt_notes + gt_sanity[2]
        notes += [n for n in dict.fromkeys(new) if n not in notes]
    columns = (*spec.metrics, *sanity.keys)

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
            **_window_protocol(windows, spec),
            "r_precision_batch": R_PRECISION_BATCH,
            "seeds": f"repeat r uses seed {settings.seed} + r",
            "confidence": f"{round(CONFIDENCE * 100)}% interval half-width, Student's t over repeats",
        },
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
) -> tuple[Bank, _PairedScores]:
    """One pass over the test items: the feature banks and paired scores of the real motions (no ``generator``)
    or of one repeat's generated motions (their text bank is the real captions', so it is not recomputed);
    ``sanity`` accumulates the motion-sanity metrics of the same motions."""
    names = [n for n in spec.banks if generator is None or n != "text"]
    banks: dict[str, list[Tensor]] = {name: [] for name in names}
    paired = _PairedScores(spec, real=generator is None)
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
            guidance_form=settings.guidance_form,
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
