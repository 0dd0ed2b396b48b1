"""The contract between the core and a modality plugin.

A plugin distribution declares an entry point in the ``motioncraft.modalities`` group that
resolves to a :class:`ModalitySpec`. The spec itself is plain data: the heavy parts (feature
extractor, condition encoder, dataset adapter) are named by ``"module:attribute"`` strings and
imported only when used, so listing plugins never imports torch models.
"""

from __future__ import annotations

import importlib
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: The plugin API version this core implements. A spec declaring another version is refused.
PLUGIN_API_VERSION = 1

_NAME_RE = re.compile(r"^[a-z][a-z0-9_]{1,31}$")
_REF_RE = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")


@dataclass(frozen=True)
class BranchDefaults:
    """Default control-branch configuration a modality ships (DESIGN.md §5)."""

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
    ``dataset_ref`` names the dataset adapter; ``recipes`` is a package resource folder
    (``"package:folder"``) of recipe YAML files.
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

    def problems(self) -> list[str]:
        """Everything wrong with this spec, as readable sentences (empty when valid)."""
        out: list[str] = []
        if not isinstance(self.name, str) or not _NAME_RE.match(self.name):
            out.append(f"name {self.name!r} must be 2-32 lowercase letters, digits or '_' starting with a letter")
        if self.api_version != PLUGIN_API_VERSION:
            out.append(f"plugin API version {self.api_version} is not supported (this core implements {PLUGIN_API_VERSION})")
        if not isinstance(self.feature_dim, int) or self.feature_dim <= 0:
            out.append(f"feature_dim must be a positive integer, got {self.feature_dim!r}")
        if not isinstance(self.feature_rate, int | float) or not self.feature_rate > 0:
            out.append(f"feature_rate must be a positive number of frames per second, got {self.feature_rate!r}")
        for attr in ("extractor_ref", "encoder_ref", "dataset_ref"):
            ref = getattr(self, attr)
            if ref is None and attr == "dataset_ref":
                continue
            if not isinstance(ref, str) or not _REF_RE.match(ref):
                out.append(f"{attr} must look like 'package.module:attribute', got {ref!r}")
        if self.recipes is not None and (not isinstance(self.recipes, str) or ":" not in self.recipes):
            out.append(f"recipes must look like 'package:folder', got {self.recipes!r}")
        if not isinstance(self.branch, BranchDefaults) or self.branch.num_blocks < 1:
            out.append("branch must be a BranchDefaults with num_blocks >= 1")
        elif not isinstance(self.branch.local_parts, tuple) or not all(
            isinstance(p, str) for p in self.branch.local_parts
        ):
            out.append(f"branch.local_parts must be a tuple of body-part names, got {self.branch.local_parts!r}")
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
