"""Scoring one row of an MC-Bench table: feature banks, paired metrics, FID / Diversity / R-Precision, summaries.

A row is the ground truth or one generation repeat. :func:`score_row` turns its feature banks (:data:`BANKS`)
and its :class:`PairedScores` into ``(values, counts, notes)``; :func:`summarize` aggregates repeats.

Plugin metrics (a spec's ``metric_refs``) are ``torchmetrics.Metric`` classes constructed without arguments.
They set the class attributes ``key`` (their results.json key, lowercase), ``higher_is_better`` and optionally
``label`` (their table column), and are updated per test batch with ``update(motion, batch)``: ``motion`` the
``(B, F, 322)`` raw motions scored (generated, or the ground truth itself for the GT row) and ``batch`` the
collated test batch (ground-truth ``motion``, ``frame_mask``, ``present``, ``cond``, ``cond_mask``, ``rate``).
``compute()`` returns the figure, or a dict holding it under ``key`` next to integer sample counts.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torch import Tensor

from motioncraft.evaluation.features import FEATURE_SETS, body_features, hand_features
from motioncraft.evaluation.metrics import (
    BeatAlignmentScore,
    Diversity,
    FaceL2,
    FrechetDistance,
    MultimodalDistance,
    RPrecision,
    beats_from_times,
)
from motioncraft.evaluation.tasks import TaskSpec
from motioncraft.motion.layout import SLICES

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.evaluation.evaluator import TextMotionEvaluator

__all__ = ["BANKS", "CONFIDENCE", "R_PRECISION_BATCH", "PairedScores", "condition_beats", "score_row", "summarize"]

#: confidence level of the reported intervals
CONFIDENCE = 0.95
#: R-Precision ranks a caption's motion among this many (Guo et al. 2022)
R_PRECISION_BATCH = 32

Bank = dict[str, Tensor]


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


def condition_beats(task: TaskSpec, batch: Mapping[str, Any], num_frames: int) -> Tensor:
    """``(B, num_frames)`` bool beats of the batch's condition, read by the modality's beat reader per item."""
    m = task.modality
    if task.beats is None or m is None:
        raise ValueError(f"task {task.name} has no beat reader")
    cond, mask, rate = batch["cond"][m], batch["cond_mask"][m], float(batch["rate"][m])
    times = [
        np.asarray(task.beats(cond[i, mask[i]].numpy(), rate), dtype=np.float64).tolist() for i in range(cond.shape[0])
    ]
    return beats_from_times(times, num_frames)


class PairedScores:
    """The metrics that compare each generated item with its own ground truth or condition (Face L2, beats)."""

    def __init__(self, spec: TaskSpec, *, real: bool):
        self.spec = spec
        self.face = FaceL2(check_copied=not real) if "face_l2" in spec.metrics else None
        self.beats = BeatAlignmentScore() if "beat_align" in spec.metrics else None
        self.plugin = {key: cls() for key, cls in spec.plugin_metrics.items()}

    def update(self, batch: Mapping[str, Any], motion: Tensor) -> None:
        frame_mask = batch["frame_mask"]
        if self.face is not None:
            self.face.update(motion, batch["motion"], batch["present"], frame_mask)
        if self.beats is not None:
            from motioncraft.skeleton import motion_forward_kinematics

            beats = condition_beats(self.spec, batch, motion.shape[1]) & frame_mask
            positions = motion_forward_kinematics(motion.double(), betas_from_motion=False).positions
            self.beats.update(positions, beats, frame_mask)
        for metric in self.plugin.values():
            metric.update(motion, batch)

    def compute(self) -> tuple[dict[str, float | None], dict[str, dict[str, int]], list[str]]:
        values: dict[str, float | None] = {}
        counts: dict[str, dict[str, int]] = {}
        notes: list[str] = []
        for key, metric in (("face_l2", self.face), ("beat_align", self.beats), *self.plugin.items()):
            if metric is None:
                continue
            try:
                out = metric.compute()
            except ValueError as exc:  # undefined here (no face data / no beats): reported, not faked
                values[key], counts[key] = None, {}
                notes.append(f"{self.spec.info(key).label}: {exc}")
                continue
            out = dict(out) if isinstance(out, Mapping) else {key: out}  # a copy: torchmetrics caches its dict
            values[key] = float(out.pop(key))
            counts[key] = {k: int(v) for k, v in out.items()}
        return values, counts, notes


# ------------------------------------------------------------------------------------------------ scoring
def score_row(
    spec: TaskSpec, real: Bank, row: Bank, paired: PairedScores, seed: int, diversity_pairs: int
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
                notes += [f"{spec.info(key).label}: {n}" for n in fid_notes]
        if "diversity" in spec.metrics:
            features = _diversity_space(spec, real, row)
            div = Diversity(num_pairs=diversity_pairs, seed=seed)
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
