"""MC-Bench task definitions: what each task scores, built from the plugin spec of its condition modality.

Text-to-motion (``t2m``) is the core's own task. Every other task is the one of an installed modality: its
:class:`~motioncraft.plugins.spec.ModalitySpec` says which generic metrics apply (FID_H, FID_B, Diversity, Face
L2, Beat Alignment), its windows, its beat reader and any extra ``torchmetrics`` metrics, so
``motioncraft eval --modality NAME`` scores a modality the core has never heard of. A spec's ``task`` name
(``s2g``, ``m2d``) is the name of its MC-Bench table and an alias of the modality (``--task s2g``).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from motioncraft.errors import ConfigError

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.plugins.registry import Registry
    from motioncraft.plugins.spec import ModalitySpec

__all__ = [
    "METRICS",
    "TASKS",
    "TEXT_TO_MOTION",
    "MetricInfo",
    "TaskSpec",
    "installed_tasks",
    "modality_task",
    "resolve_task",
]


@dataclass(frozen=True)
class MetricInfo:
    """How a metric is shown: column label, optional group (``R Precision``) and direction."""

    label: str
    higher_is_better: bool
    group: str | None = None

    @property
    def arrow(self) -> str:
        return "↑" if self.higher_is_better else "↓"


#: Every core metric the runner reports, by key (results.json uses the keys, tables the labels).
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

#: ``(features (T, D) ndarray, feature_rate) -> beat times in seconds``
BeatReader = Callable[[Any, float], Any]


@dataclass(frozen=True)
class TaskSpec:
    """One MC-Bench task: its condition modality, test windows, metric columns (table order) and feature banks."""

    name: str
    title: str
    #: the condition modality the generator needs (None: text only)
    modality: str | None
    #: column order of the table (plugin metrics last)
    metrics: tuple[str, ...]
    #: per-item features computed for real and generated motions (see :data:`~.scoring.BANKS`)
    banks: tuple[str, ...]
    #: the bank Diversity is measured in ("motion": evaluator embeddings; "body": standardised FID_B features)
    diversity_space: str
    #: the R-Precision / MM-Dist / FID-on-embeddings metrics need the text–motion evaluator
    needs_evaluator: bool
    #: default test window and stride in motion frames (modality tasks)
    window: int | None = None
    stride: int | None = None
    #: the modality's beat reader (Beat Alignment Score)
    beats: BeatReader | None = field(default=None, compare=False)
    #: the modality's dataset adapter (``ModalitySpec.dataset_ref``); None: plain ``FixedWindows``
    dataset: Callable[..., Any] | None = field(default=None, compare=False)
    #: plugin ``torchmetrics.Metric`` classes, by results.json key
    plugin_metrics: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def info(self, key: str) -> MetricInfo:
        """How metric ``key`` of this task is shown."""
        if key in METRICS:
            return METRICS[key]
        cls = self.plugin_metrics[key]
        return MetricInfo(str(getattr(cls, "label", key)), bool(cls.higher_is_better))


#: Text-to-motion, the core's own task.
TEXT_TO_MOTION = TaskSpec(
    name="t2m",
    title="Text-to-Motion",
    modality=None,
    metrics=("top1", "top2", "top3", "fid", "diversity", "mm_dist"),
    banks=("text", "motion"),
    diversity_space="motion",
    needs_evaluator=True,
)

#: The tasks the core defines itself; modality tasks come from the installed plugins (:func:`installed_tasks`).
TASKS: Mapping[str, TaskSpec] = MappingProxyType({"t2m": TEXT_TO_MOTION})


def modality_task(spec: ModalitySpec) -> TaskSpec:
    """The task of a modality: its spec's metrics, windows, beat reader, dataset adapter and plugin metrics.

    Imports the plugin's beat reader, dataset adapter and metric classes; :class:`ConfigError` when a plugin
    metric is not a usable ``torchmetrics.Metric`` class.
    """
    plugin_metrics = {}
    for ref, cls in zip(spec.metric_refs, spec.load_metric_classes(), strict=True):
        key = _plugin_metric_key(spec.name, ref, cls)
        if key in METRICS or key in plugin_metrics or key in spec.metrics:
            raise ConfigError(f"metric {ref} of modality {spec.name!r} reuses the results key {key!r}")
        plugin_metrics[key] = cls
    banks = tuple(
        b
        for b, needs in (("body", ("fid_b", "diversity")), ("hands", ("fid_h",)))
        if any(m in spec.metrics for m in needs)
    )
    return TaskSpec(
        name=spec.task_name,
        title=spec.task_title,
        modality=spec.name,
        metrics=(*spec.metrics, *plugin_metrics),
        banks=banks,
        diversity_space="body",
        needs_evaluator=False,
        window=spec.window,
        stride=spec.stride,
        beats=spec.load_beat_reader(),
        dataset=None if spec.dataset_ref is None else spec.load_dataset_adapter(),
        plugin_metrics=MappingProxyType(plugin_metrics),
    )


def installed_tasks(registry: Registry) -> dict[str, ModalitySpec]:
    """The spec of every installed modality by its task name (``"s2g"`` -> the speech spec)."""
    return {spec.task_name: spec for spec in registry.specs().values()}


def resolve_task(task: str | None, modality: str | None, registry: Registry) -> TaskSpec:
    """The task to score: ``modality``'s when given (``task`` may repeat its task name), else ``task``
    (``t2m`` or a modality's task name); :class:`ConfigError` / :class:`PluginError` naming what is missing."""
    if modality is not None:
        spec = registry.get(modality)  # PluginError with the install hint
        if task not in (None, "t2m", spec.task_name, spec.name):
            raise ConfigError(f"task {task!r} does not go with modality {modality!r} (its task is {spec.task_name})")
        return modality_task(spec)
    if task is None or task in TASKS:
        return TASKS[task or "t2m"]
    by_task = installed_tasks(registry)
    if task in by_task:
        return modality_task(by_task[task])
    if task in registry.specs():
        return modality_task(registry.get(task))
    known = ", ".join([*TASKS, *sorted(by_task)])
    raise ConfigError(f"unknown task {task!r}; expected one of {known} (or --modality NAME of an installed plugin)")


def _plugin_metric_key(modality: str, ref: str, cls: Any) -> str:
    from torchmetrics import Metric

    if not (inspect.isclass(cls) and issubclass(cls, Metric)):
        raise ConfigError(f"metric {ref} of modality {modality!r} is not a torchmetrics.Metric class")
    key = getattr(cls, "key", None)
    if not isinstance(key, str) or not key.isidentifier() or key != key.lower():
        raise ConfigError(f"metric {ref} of modality {modality!r} needs a class attribute key (a lowercase name)")
    if not isinstance(cls.higher_is_better, bool):
        raise ConfigError(f"metric {ref} of modality {modality!r} must set higher_is_better to True or False")
    return key
