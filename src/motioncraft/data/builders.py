"""The table of dataset builders behind ``motioncraft data build NAME``, and the ``mix`` builder.

A builder is a function ``build(out_dir, *, overwrite=False, progress=True, ...) -> Path`` that writes a dataset
with :class:`~motioncraft.data.store.DatasetWriter`. It may take the user's source copy as ``src`` (one path) or
``sources`` (several); its other keyword parameters become command-line options. Builders are named by
``"module:function"`` and imported only when used.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any

from motioncraft.data.progress import progress_iter
from motioncraft.data.store import DatasetWriter, MotionStore
from motioncraft.errors import ConfigError

BUILDERS: MappingProxyType[str, str] = MappingProxyType(
    {
        "synth": "motioncraft.data.synth:build_synth",
        "humanml3d": "motioncraft.data.converters.humanml3d:build",
        "beat2": "motioncraft.data.converters.beat2:build",
        "finedance": "motioncraft.data.converters.finedance:build",
        "folder": "motioncraft.data.converters.folder:build",
        "mix": "motioncraft.data.builders:build_mix",
    }
)


def load_builder(name: str) -> Callable[..., Path]:
    """The builder function registered as ``name``; a clear :class:`ConfigError` if unknown or not installed."""
    ref = BUILDERS.get(name)
    if ref is None:
        raise ConfigError(f"unknown dataset {name!r}; available builders: {', '.join(sorted(BUILDERS))}")
    module_name, _, attr = ref.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name is not None and module_name.startswith(exc.name):
            raise ConfigError(
                f"the {name!r} dataset builder is not available in this MotionCraft installation "
                f"({module_name} is missing)"
            ) from None
        raise ConfigError(f"the {name!r} dataset builder needs the missing package {exc.name!r}") from None
    fn = getattr(module, attr, None)
    if not callable(fn):
        raise ConfigError(f"the {name!r} dataset builder is broken: {ref} is not a function")
    return fn


def builder_available(name: str) -> bool:
    """True when the builder ``name`` can be imported."""
    try:
        load_builder(name)
    except ConfigError:
        return False
    return True


def build_mix(
    sources: Sequence[str | Path],
    out_dir: str | Path,
    *,
    overwrite: bool = False,
    progress: bool = True,
    name: str = "mix",
) -> Path:
    """Combine built datasets into one (the paper's Mix): ids become ``<dataset name>/<id>``, splits and
    per-sequence ``present`` masks are kept, statistics are recomputed over the union's train split."""
    if len(sources) < 1:
        raise ConfigError("mix needs at least one source dataset (--src DIR, repeatable)")
    stores = [MotionStore.open(s) for s in sources]
    names = [s.name for s in stores]
    if len(set(names)) != len(names):
        raise ConfigError(f"mix sources must have distinct dataset names, got {', '.join(names)}")
    rates: dict[str, float] = {}
    for store in stores:
        for m, info in store.modalities.items():
            if rates.setdefault(m, info.rate) != info.rate:
                raise ConfigError(
                    f"modality {m!r} has rate {info.rate:g} in {store.name!r} but {rates[m]:g} elsewhere",
                    path=store.path,
                )
    licences = list(dict.fromkeys(f"{s.name}: {lic}" for s in stores for lic in s.manifest.get("licences", [])))
    params = {"sources": [str(Path(s).resolve()) for s in sources]}
    items = [(store, seq) for store in stores for seq in store]
    with DatasetWriter(
        out_dir,
        name=name,
        licence=licences,
        sources=[s.path for s in stores],
        overwrite=overwrite,
        params=params,
        modalities=rates,
        description=f"mix of {', '.join(names)}",
    ) as writer:
        for store, seq in progress_iter(items, len(items), f"mixing {', '.join(names)}", enabled=progress):
            seq_id = f"{store.name}/{seq.id}"
            if writer.has(seq_id):
                continue
            audio: Any = store.audio_path(seq)
            writer.add(
                seq_id,
                motion=store.motion(seq),
                present=store.present(seq),
                split=seq.split,
                captions=list(seq.captions),
                features={m: store.features(seq, m) for m in seq.features},
                audio=audio,
                meta={**seq.meta, "dataset": store.name, "source_id": seq.id},
            )
    return writer.path
