"""The contract between the core and a modality plugin.

A plugin distribution declares an entry point in the ``motioncraft.modalities`` group that
resolves to a :class:`ModalitySpec`. The spec itself is plain data: the heavy parts (feature
extractor, condition encoder, dataset adapter) are named by ``"module:attribute"`` strings and
imported only when used, so listing plugins never imports torch models.

Besides the parts, a spec carries what the core needs to train and score the modality without knowing it:
its default window and stride, which generic MC-Bench metrics apply, an optional beat reader for the Beat
Alignment Score and optional extra ``torchmetrics`` metrics (CONTRIBUTING.md, "Writing a modality plugin").
"""

from __future__ import annotations

import importlib
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: The plugin API version this core implements (2 added the window, metric and beat fields).
PLUGIN_API_VERSION = 2
#: The versions it reads: a version-1 spec is read with the defaults of the fields version 2 added.
SUPPORTED_API_VERSIONS: tuple[int, ...] = (1, 2)
#: The generic MC-Bench metrics a modality can ask for (``ModalitySpec.metrics``), by results.json key:
#: FID_H, FID_B, Diversity of the FID_B features, Face L2 against the ground truth, Beat Alignment Score.
GENERIC_METRICS: tuple[str, ...] = ("fid_h", "fid_b", "diversity", "face_l2", "beat_align")

_NAME_RE = re.compile(r"^[a-z][a-z0-9_]{1,31}$")
_REF_RE = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")


@dataclass(frozen=True)
class BranchDefaults:
    """Default control-branch configuration a modality ships (docs/design.md §5)."""

    #: number of backbone blocks copied into the branch (K)
    num_blocks: int = 2
    #: width of the condition encoder's output before the zero-initialised input projection
    cond_dim: int = 128
    #: default per-branch scale at generation time
    scale: float = 1.0
    #: default guidance weight of this condition at generation time
    guidance: float = 2.5
    #: body parts (``motioncraft.motion.layout.PART_NAMES``) whose encoders/decoders also train with
    #: ``unfreeze: local_parts``, the paper's Local-Unfreeze: those the signal drives (speech: hands, face)
    local_parts: tuple[str, ...] = ()


@dataclass(frozen=True)
class ModalitySpec:
    """What a control modality provides. Everything but the four ``*_ref`` strings is plain data.

    ``extractor_ref`` names a callable ``(source, sample_rate=None) -> np.ndarray`` of shape
    ``(T, feature_dim)`` sampled at ``feature_rate`` Hz, where ``source`` is a file path or a 1-D/2-D
    array of samples. ``encoder_ref`` names an ``nn.Module`` class constructed as
    ``Encoder(feature_dim=..., out_dim=..., feature_rate=..., motion_fps=...)`` mapping
    ``(B, T, feature_dim)`` features to ``(B, F, out_dim)`` motion-rate states.
    ``dataset_ref`` names the dataset adapter, a class or callable
    ``(store, split, window, stride, *, train=None, normalizer=None, normalize=True)`` returning a
    :class:`~motioncraft.data.windows.FixedWindows`-like dataset (``MotionDataModule`` and ``motioncraft eval``
    cut their windows with it; None: plain ``FixedWindows``); ``recipes`` is a package resource folder
    (``"package:folder"``) of recipe YAML files.

    ``window``/``stride`` are the default training and evaluation windows in motion frames. ``metrics`` are the
    generic metrics (:data:`GENERIC_METRICS`) scored for this modality, in table column order. ``beats_ref``
    names ``(features (T, feature_dim) ndarray, feature_rate) -> beat times in seconds`` (the condition's beats
    for the Beat Alignment Score; needed by ``"beat_align"``). ``metric_refs`` name extra ``torchmetrics.Metric``
    classes (see :mod:`motioncraft.evaluation.scoring`). ``task``/``title`` name the MC-Bench table its scores
    go in (``"s2g"``, ``"Speech-to-Gesture"``; default: the modality's name); ``task`` is also accepted where a
    recipe or ``motioncraft eval --task`` names a task.
    """

    name: str
    api_version: int
    version: str
    description: str
    feature_dim: int
    feature_rate: float
    extractor_ref: str
    encoder_ref: str
    dataset_ref: str | None = None
    recipes: str | None = None
    input_suffixes: tuple[str, ...] = ()
    branch: BranchDefaults = field(default_factory=BranchDefaults)
    window: int = 64
    stride: int = 64
    metrics: tuple[str, ...] = ("fid_h", "fid_b", "diversity")
    beats_ref: str | None = None
    metric_refs: tuple[str, ...] = ()
    task: str | None = None
    title: str | None = None
    #: optional: names a class ``(sample_rate) -> stream`` whose ``push(samples)`` returns the feature frames now
    #: final, ``pending()`` the provisional frames still waiting for look-ahead and ``finish()`` the rest
    #: (live input, :mod:`motioncraft.generation.streaming`); None: the modality cannot be streamed
    streamer_ref: str | None = None

    @property
    def task_name(self) -> str:
        """The MC-Bench task this modality is scored as (results.json ``task``): ``task`` or the name."""
        return self.task or self.name

    @property
    def task_title(self) -> str:
        """The title of its results table: ``title`` or ``"<Name>-to-Motion"``."""
        return self.title or f"{self.name.replace('_', ' ').title()}-to-Motion"

    def problems(self) -> list[str]:
        """Everything wrong with this spec, as readable sentences (empty when valid)."""
        out: list[str] = []
        if not isinstance(self.name, str) or not _NAME_RE.match(self.name):
            out.append(f"name {self.name!r} must be 2-32 lowercase letters, digits or '_' starting with a letter")
        if self.api_version not in SUPPORTED_API_VERSIONS:
            supported = ", ".join(map(str, SUPPORTED_API_VERSIONS))
            out.append(f"plugin API version {self.api_version} is not supported (this core reads {supported})")
        if not isinstance(self.feature_dim, int) or self.feature_dim <= 0:
            out.append(f"feature_dim must be a positive integer, got {self.feature_dim!r}")
        if not isinstance(self.feature_rate, int | float) or not self.feature_rate > 0:
            out.append(f"feature_rate must be a positive number of frames per second, got {self.feature_rate!r}")
        for attr in ("extractor_ref", "encoder_ref", "dataset_ref", "beats_ref", "streamer_ref"):
            ref = getattr(self, attr)
            if ref is None and attr in ("dataset_ref", "beats_ref", "streamer_ref"):
                continue
            if not isinstance(ref, str) or not _REF_RE.match(ref):
                out.append(f"{attr} must look like 'package.module:attribute', got {ref!r}")
        out += self._scoring_problems()
        if self.recipes is not None and (not isinstance(self.recipes, str) or ":" not in self.recipes):
            out.append(f"recipes must look like 'package:folder', got {self.recipes!r}")
        if not isinstance(self.branch, BranchDefaults) or self.branch.num_blocks < 1:
            out.append("branch must be a BranchDefaults with num_blocks >= 1")
        elif not isinstance(self.branch.local_parts, tuple) or not all(
            isinstance(p, str) for p in self.branch.local_parts
        ):
            out.append(f"branch.local_parts must be a tuple of body-part names, got {self.branch.local_parts!r}")
        return out

    def _scoring_problems(self) -> list[str]:
        out: list[str] = []
        for attr in ("window", "stride"):
            value = getattr(self, attr)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                out.append(f"{attr} must be a positive number of motion frames, got {value!r}")
        if not isinstance(self.metrics, tuple) or not all(m in GENERIC_METRICS for m in self.metrics):
            out.append(f"metrics must be a tuple of {', '.join(GENERIC_METRICS)}, got {self.metrics!r}")
        elif len(set(self.metrics)) != len(self.metrics):
            out.append(f"metrics lists a metric twice: {self.metrics!r}")
        elif "beat_align" in self.metrics and self.beats_ref is None:
            out.append("metrics has 'beat_align' but no beats_ref names the beat reader it needs")
        if not isinstance(self.metric_refs, tuple) or not all(
            isinstance(r, str) and _REF_RE.match(r) for r in self.metric_refs
        ):
            out.append(f"metric_refs must be a tuple of 'package.module:Class' strings, got {self.metric_refs!r}")
        for attr in ("task", "title"):
            value = getattr(self, attr)
            if value is not None and (not isinstance(value, str) or not value.strip()):
                out.append(f"{attr} must be a non-empty string or None, got {value!r}")
        if self.task is not None and isinstance(self.task, str) and not _NAME_RE.match(self.task):
            out.append(f"task {self.task!r} must be 2-32 lowercase letters, digits or '_' starting with a letter")
        return out

    # -- lazy access to the heavy parts -------------------------------------------------
    def load_extractor(self) -> Any:
        return resolve_ref(self.extractor_ref)

    def load_encoder_class(self) -> Any:
        return resolve_ref(self.encoder_ref)

    def load_dataset_adapter(self) -> Any:
        if self.dataset_ref is None:
            raise LookupError(f"modality {self.name!r} ships no dataset adapter")
        return resolve_ref(self.dataset_ref)

    def load_beat_reader(self) -> Any:
        """The beat reader ``(features, feature_rate) -> beat times (s)``, or None when the spec has none."""
        return None if self.beats_ref is None else resolve_ref(self.beats_ref)

    def load_streamer_class(self) -> Any:
        """The incremental feature extractor class of ``streamer_ref``, or None when the spec has none."""
        return None if self.streamer_ref is None else resolve_ref(self.streamer_ref)

    def load_metric_classes(self) -> list[Any]:
        """The extra ``torchmetrics.Metric`` classes of ``metric_refs``, in order."""
        return [resolve_ref(ref) for ref in self.metric_refs]

    def extract(self, source: Any, sample_rate: int | None = None) -> Any:
        """Features ``(T, feature_dim)`` at ``feature_rate`` Hz from a path or an array of samples."""
        return self.load_extractor()(source, sample_rate=sample_rate)

    def recipe_dir(self) -> Path | None:
        """The folder holding this modality's shipped recipes, if any."""
        if self.recipes is None:
            return None
        package, folder = self.recipes.split(":", 1)
        from importlib.resources import files

        return Path(str(files(package).joinpath(folder)))


def resolve_ref(ref: str) -> Any:
    """Import ``"package.module:attr.sub"`` and return the attribute."""
    module_name, _, attr = ref.partition(":")
    obj: Any = importlib.import_module(module_name)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj
