"""Motion-sanity scoring of an evaluation run: the metrics of :mod:`motioncraft.evaluation.metrics.sanity` for the
ground truth and every repeat, and (text-to-motion) root travel per action against the ground truth.

None of it needs the learned evaluator. :class:`SanityRun` is what :func:`motioncraft.evaluation.runner.evaluate`
drives: it estimates the floor once from the real test items, hands out one :class:`SanityScores` accumulator
per pass (the real one first), turns each into metric values for a table row, and summarises the travel groups.

**Floor.** Foot contact and penetration are measured at the soles (each foot joint's height less its rest height
above the sole for the body's shape, :func:`~motioncraft.evaluation.metrics.sanity.sole_heights`). The floor is
the median over the real test items of their own floor estimate (the 5 % quantile over frames of the lowest
sole, :func:`~motioncraft.evaluation.metrics.sanity.reference_floor`; about y = 0, where every dataset we build
stands), applied unchanged to the generated motions, so a generated body sunk into the floor is measured as such.

**Travel groups** (text-to-motion): test clips are grouped by what they ask for. Clips whose metadata lists
their actions (the synthetic dataset: ``meta["actions"]``) are grouped by their first action and its direction
("walk forward"); other clips by their first caption (lower case, without the final full stop). Per group the
report gives the median travel of the real and of the generated clips; ``travel_ratio`` is the median over the
*travelling* groups (real median at least :data:`TRAVELLING` metres) of generated median / real median.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, cast

import torch
from torch import Tensor

from motioncraft.evaluation.metrics.sanity import (
    BodyAngularSpeed,
    FootLift,
    FootSkatingRatio,
    GroundPenetration,
    JointJerk,
    MotionEnergyRatio,
    RootBob,
    RootJitter,
    RootStep,
    RootTravel,
    reference_floor,
    sole_heights,
)
from motioncraft.motion.layout import FPS, SLICES
from motioncraft.skeleton.fk import joint_positions

__all__ = [
    "SANITY_METRICS",
    "TRAVELLING",
    "SanityInfo",
    "SanityRun",
    "SanityScores",
    "dataset_floor",
    "motion_batch",
    "sanity_metrics",
    "score_motions",
    "travel_group",
]

#: a group whose real clips travel at least this far (median, metres) counts in ``travel_ratio``
TRAVELLING = 0.5


@dataclass(frozen=True)
class SanityInfo:
    """How a sanity metric is shown: column label and unit (no direction: the ground-truth row is the target)."""

    label: str
    unit: str

    @property
    def header(self) -> str:
        return f"{self.label} ({self.unit})" if self.unit else self.label


#: Every sanity metric, by key (results.json uses the keys), in table order.
SANITY_METRICS: Mapping[str, SanityInfo] = MappingProxyType(
    {
        "root_travel": SanityInfo("Root travel", "m"),
        "travel_ratio": SanityInfo("Travel ratio", "gen/GT"),
        "root_step": SanityInfo("Root step", "cm/frame"),
        "root_bob": SanityInfo("Root bob", "cm/frame"),
        "root_jitter": SanityInfo("Root jitter", "cm/frame"),
        "body_angular_speed": SanityInfo("Body ang. speed", "rad/s"),
        "joint_jerk": SanityInfo("Jerk", "m/s³"),
        "foot_skating": SanityInfo("Foot skating", "ratio"),
        "foot_lift": SanityInfo("Foot lift", "cm"),
        "penetration": SanityInfo("Penetration", "cm"),
        "penetration_frames": SanityInfo("Penetrating", "frames"),
        "energy_body": SanityInfo("Energy body", "gen/GT"),
        "energy_hands": SanityInfo("Energy hands", "gen/GT"),
    }
)


def sanity_metrics(modality: str | None) -> tuple[str, ...]:
    """The sanity metrics of a task: all of them; the travel ratio only for text-to-motion (``modality`` None)."""
    return tuple(k for k in SANITY_METRICS if k != "travel_ratio" or modality is None)


def _first_action(info: Any) -> Mapping[str, Any] | None:
    actions = (info.meta or {}).get("actions")
    if isinstance(actions, Sequence) and actions and isinstance(actions[0], Mapping) and actions[0].get("action"):
        return actions[0]
    return None


def travel_group(info: Any) -> str:
    """The travel group of a :class:`~motioncraft.data.store.SequenceInfo`: first action (+ direction) or caption."""
    first = _first_action(info)
    if first is not None:
        words = [str(first["action"]), *([str(first["direction"])] if first.get("direction") else [])]
        return " ".join(words).replace("_", " ")
    caption = info.captions[0] if info.captions else ""
    return caption.strip().lower().rstrip(".").strip() or "(no caption)"


def _grouping(sequences: Sequence[Any]) -> str:
    by_action = sum(_first_action(s) is not None for s in sequences)
    if by_action == len(sequences):
        return "first action and direction (sequence metadata)"
    if by_action == 0:
        return "first caption"
    return f"first action and direction ({by_action} clips with action metadata), else first caption"


def _median(values: Sequence[float]) -> float:
    return float(torch.tensor(values, dtype=torch.float64).quantile(0.5))  # the mean of the middle two


def dataset_floor(batches: Sequence[Mapping[str, Any]] | Any) -> float:
    """The floor (metres, sole level) of real batches (collated dicts with ``motion`` and ``frame_mask``):
    the median over their sequences of :func:`~motioncraft.evaluation.metrics.sanity.reference_floor`."""
    floors = []
    for batch in batches:
        motion = batch["motion"].double()
        floors.append(reference_floor(sole_heights(motion, joint_positions(motion)), batch["frame_mask"]))
    if not floors:
        raise ValueError("the floor needs at least one real sequence")
    return _median(torch.cat(floors).tolist())


class SanityScores:
    """The sanity metrics of one pass (the real motions, or one repeat's generated motions).

    ``reference`` is the real pass's scores (generated passes): the energy ratio and the travel ratio divide by
    it. The real pass scores itself against itself (ratios of 1).
    """

    def __init__(
        self,
        *,
        floor: float,
        groups: Mapping[str, str] | None = None,
        reference: SanityScores | None = None,
        fps: float = FPS,
    ) -> None:
        self.floor, self.groups, self.reference, self.fps = float(floor), groups, reference, fps
        self.frame_metrics = {
            "root_step": RootStep(fps=fps),
            "root_bob": RootBob(fps=fps),
            "root_jitter": RootJitter(fps=fps),
            "body_angular_speed": BodyAngularSpeed(fps=fps),
            "joint_jerk": JointJerk(fps=fps),
            "foot_skating": FootSkatingRatio(floor=self.floor, fps=fps),
            "foot_lift": FootLift(fps=fps),
        }
        self.penetration = GroundPenetration(floor=self.floor)
        self.travel = RootTravel()
        self.ids: list[str] = []
        # the real speeds enter every ratio: a generated pass starts from a copy of the real pass's state
        # Metric.clone() is typed to return a Metric; it is a deepcopy of the MotionEnergyRatio
        self.energy: MotionEnergyRatio = (
            MotionEnergyRatio(fps=fps) if reference is None else cast(MotionEnergyRatio, reference.energy.clone())
        )

    @property
    def real(self) -> bool:
        return self.reference is None

    def update(self, batch: Mapping[str, Any], motion: Tensor) -> None:
        """Add one batch: ``motion (B, F, 322)`` raw, scored on ``batch["frame_mask"]``."""
        frame_mask = batch["frame_mask"]
        motion = motion.detach().double()
        joints = joint_positions(motion)
        for metric in self.frame_metrics.values():
            metric.update(motion, frame_mask, joints=joints)
        self.penetration.update(motion, frame_mask, joints=joints)
        self.travel.update(motion, frame_mask)
        self.ids += list(batch["id"])
        has_hands = batch["present"][:, SLICES["pose_hand"]].all(-1)
        self.energy.update(motion, frame_mask, real=False, joints=joints, has_hands=has_hands)
        if self.real:  # the ground truth against itself
            self.energy.update(motion, frame_mask, real=True, joints=joints, has_hands=has_hands)

    def group_travels(self) -> dict[str, list[float]]:
        """Each travel group's per-clip travels (metres); empty without groups."""
        if self.groups is None:
            return {}
        out: dict[str, list[float]] = {}
        for item, travel in zip(self.ids, self.travel.travels.tolist(), strict=True):
            out.setdefault(self.groups[item], []).append(travel)
        return out

    def group_medians(self) -> dict[str, float]:
        return {group: _median(values) for group, values in self.group_travels().items()}

    def travel_ratio(self) -> tuple[float | None, int]:
        """``(median ratio over travelling groups, number of travelling groups)``."""
        real = (self.reference or self).group_medians()
        mine = self.group_medians()
        ratios = [mine[g] / real[g] for g in real if real[g] >= TRAVELLING and g in mine]
        return (_median(ratios) if ratios else None), len(ratios)

    def compute(self, keys: Sequence[str]) -> tuple[dict[str, float | None], dict[str, dict[str, int]], list[str]]:
        """``(values, counts, notes)`` of the sanity metrics ``keys`` for a table row."""
        values: dict[str, float | None] = {}
        counts: dict[str, dict[str, int]] = {}
        notes: list[str] = []

        def undefined(key: str, why: str) -> None:
            values[key], counts[key] = None, {}
            notes.append(f"{SANITY_METRICS[key].label}: undefined: {why}")

        def put(key: str, compute: Callable[[], dict[str, Tensor]], value_key: str, count_keys: Sequence[str]):
            try:
                out = dict(compute())
            except ValueError as exc:  # too few frames for the difference: reported, not faked
                undefined(key, str(exc))
                return
            v = float(out[value_key])
            if not math.isfinite(v):
                undefined(key, "no test item's ground truth has finger data" if key == "energy_hands" else "NaN")
                return
            values[key], counts[key] = v, {k: int(out[k]) for k in count_keys}

        frame_counts = ("num_sequences", "num_frames")
        for key, metric in self.frame_metrics.items():
            if key in keys:
                put(key, metric.compute, key, frame_counts)
        for key in ("penetration", "penetration_frames"):
            if key in keys:
                put(key, self.penetration.compute, key, frame_counts)
        if "root_travel" in keys:
            put("root_travel", self.travel.compute, "root_travel", ("num_sequences",))
        for key in ("energy_body", "energy_hands"):
            if key in keys:
                put(key, self.energy.compute, key, ("num_frames_real", "num_frames_generated"))
        if "travel_ratio" in keys:
            ratio, groups = self.travel_ratio()
            if ratio is None:
                undefined("travel_ratio", f"no group of test clips travels {TRAVELLING} m or more")
            else:
                values["travel_ratio"], counts["travel_ratio"] = ratio, {"num_groups": groups}
        return values, counts, notes


def motion_batch(motions: Sequence[Tensor], ids: Sequence[str] | None = None) -> tuple[dict[str, Any], Tensor]:
    """Raw ``(F_i, 322)`` motions as one zero-padded ``(B, F, 322)`` batch and the dict :meth:`SanityScores.update`
    reads (``frame_mask``, ``present`` all True, ``id``: ``ids`` or ``"0"``, ``"1"``, ...)."""
    if not motions:
        raise ValueError("motion_batch needs at least one motion")
    lengths = [int(m.shape[0]) for m in motions]
    out = torch.zeros(len(motions), max(lengths), motions[0].shape[-1], dtype=torch.float64)
    for i, m in enumerate(motions):
        out[i, : lengths[i]] = m.detach().double().cpu()
    frame_mask = torch.arange(max(lengths))[None] < torch.tensor(lengths)[:, None]
    present = torch.ones(len(motions), out.shape[-1], dtype=torch.bool)
    names = [str(i) for i in range(len(motions))] if ids is None else list(ids)
    return {"frame_mask": frame_mask, "present": present, "id": names}, out


def score_motions(
    motions: Sequence[Tensor],
    *,
    floor: float,
    reference: SanityScores | None = None,
    groups: Mapping[str, str] | None = None,
    ids: Sequence[str] | None = None,
    fps: float = FPS,
) -> SanityScores:
    """The sanity scores of raw ``(F_i, 322)`` motions outside an evaluation run (e.g. files a user generated);
    without ``reference`` the ratios are against the motions themselves (1) and ``energy.compute()`` still
    gives their mean joint speeds."""
    scores = SanityScores(floor=floor, groups=groups, reference=reference, fps=fps)
    batch, motion = motion_batch(motions, ids)
    scores.update(batch, motion)
    return scores


class SanityRun:
    """The sanity side of one evaluation: the floor and groups of the test items, and the per-repeat records.

    ``batches`` are the real test batches (collated dicts) the floor is estimated from; ``sequences`` the test
    items' :class:`~motioncraft.data.store.SequenceInfo` (text-to-motion: one item per sequence) to group
    travels by, or None (no travel groups, e.g. speech/music windows).
    """

    def __init__(
        self,
        keys: Sequence[str],
        batches: Sequence[Mapping[str, Any]] | Any,
        *,
        sequences: Sequence[Any] | None = None,
        fps: float = FPS,
    ) -> None:
        self.keys = tuple(keys)
        self.fps = fps
        self.floor = dataset_floor(batches)
        self.groups = None if sequences is None else {s.id: travel_group(s) for s in sequences}
        self.grouping = None if sequences is None else _grouping(sequences)
        self.real = SanityScores(floor=self.floor, groups=self.groups, fps=fps)
        self._repeats: list[SanityScores] = []

    def scores(self) -> SanityScores:
        """A new accumulator for one repeat's generated motions (after the real pass)."""
        return SanityScores(floor=self.floor, groups=self.groups, reference=self.real, fps=self.fps)

    def row(self, scores: SanityScores) -> tuple[dict[str, float | None], dict[str, dict[str, int]], list[str]]:
        """The values of a table row; a generated pass is also kept for the travel-group summary."""
        if not scores.real:
            self._repeats.append(scores)
        return scores.compute(self.keys)

    def to_json(self, summarize: Callable[[Sequence[float | None]], dict[str, Any]]) -> dict[str, Any]:
        """The ``results["sanity"]`` block: metric keys, units, floor and (text-to-motion) the travel groups."""
        out: dict[str, Any] = {
            "metrics": list(self.keys),
            "units": {k: SANITY_METRICS[k].unit for k in self.keys},
            "floor_y": self.floor,
            "floor": "median over the real test items of the 5% quantile over frames of their lowest sole (m)",
            "gt_speed": self._real_speeds(),
        }
        if self.groups is not None:
            real = self.real.group_travels()
            per_repeat = [s.group_medians() for s in self._repeats]
            groups = []
            for group in sorted(real, key=lambda g: (-_median(real[g]), g)):
                gt = _median(real[group])
                generated = [medians.get(group) for medians in per_repeat]
                ratio = [None if g is None or gt <= 0 else g / gt for g in generated]
                groups.append(
                    {
                        "group": group,
                        "num_clips": len(real[group]),
                        "gt_median": gt,
                        "travelling": gt >= TRAVELLING,
                        "generated_median": summarize(generated),
                        "ratio": summarize(ratio) if gt > 0 else None,
                    }
                )
            out["travel"] = {"grouping": self.grouping, "travelling_m": TRAVELLING, "groups": groups}
        return out

    def _real_speeds(self) -> dict[str, float | None]:
        """Mean joint speeds (m/s) of the real items, body and fingers (None without finger data)."""
        out = self.real.energy.compute()
        return {
            part: (float(out[f"speed_{part}_real"]) if math.isfinite(float(out[f"speed_{part}_real"])) else None)
            for part in ("body", "hands")
        }
