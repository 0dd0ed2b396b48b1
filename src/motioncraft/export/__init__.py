"""Export motions to the files other tools read: SMPL-X npz (AMASS, BEAT2, lossless ``mc``), BVH and glTF.

    export_motion(motion, "walk.bvh")                 # format from the suffix: .bvh -> bvh, .npz -> amass, .glb -> glb
    export_motion(motion, "walk.npz", "amass", overwrite=True)
    export_motion(motion, "walk.glb", mannequin=True) # animated skeleton + the skinned wooden mannequin

The npz conventions are those of :meth:`motioncraft.motion.Motion.save`; BVH is documented in
:mod:`motioncraft.export.bvh`, glTF in :mod:`motioncraft.export.gltf`. Every file is written through an
atomic rename.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from motioncraft._lazy import lazy_exports
from motioncraft.errors import ConfigError
from motioncraft.io import check_output_path
from motioncraft.motion.motion import Motion
from motioncraft.motion.smplx_io import DEFAULT_CONVENTION

# the BVH and glTF modules load with their first use: writing npz (``motioncraft generate``'s default) skips them
_LAZY = {
    "BVH_UNITS": "motioncraft.export.bvh",
    "ROTATION_ORDERS": "motioncraft.export.bvh",
    "BvhMotion": "motioncraft.export.bvh",
    "BvhSkeleton": "motioncraft.export.bvh",
    "read_bvh": "motioncraft.export.bvh",
    "write_bvh": "motioncraft.export.bvh",
    "GltfMotion": "motioncraft.export.gltf",
    "export_gltf": "motioncraft.export.gltf",
    "read_gltf": "motioncraft.export.gltf",
}

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.export.bvh import (  # noqa: F401
        BVH_UNITS,
        ROTATION_ORDERS,
        BvhMotion,
        BvhSkeleton,
        read_bvh,
        write_bvh,
    )
    from motioncraft.export.gltf import GltfMotion, export_gltf, read_gltf  # noqa: F401

__all__ = sorted(["EXPORT_FORMATS", "ExportFormat", "export_format_for", "export_motion", *_LAZY])
__getattr__, __dir__ = lazy_exports(__name__, _LAZY)


@dataclass(frozen=True)
class ExportFormat:
    """One export target: file suffix, writer ``(motion, path, overwrite=, **options) -> Path``, a summary and
    the keyword options the writer accepts."""

    suffix: str
    write: Callable[..., Path]
    summary: str
    options: tuple[str, ...] = ()


def _save_npz(convention: str, motion: Motion, path: Path, *, overwrite: bool = False) -> Path:
    return motion.save(path, convention, overwrite=overwrite)


def _write_bvh(motion: Motion, path: Path, **options: Any) -> Path:
    from motioncraft.export.bvh import write_bvh

    return write_bvh(motion, path, **options)


def _export_gltf(motion: Motion, path: Path, **options: Any) -> Path:
    from motioncraft.export.gltf import export_gltf

    return export_gltf(motion, path, **options)


#: Format name -> how to write it. ``bvh`` accepts ``unit``, ``rotation_order`` and ``ground``; ``glb``/``gltf``
#: accept ``mannequin`` (add the skinned wooden mannequin mesh).
EXPORT_FORMATS: Mapping[str, ExportFormat] = MappingProxyType(
    {
        "mc": ExportFormat(".npz", partial(_save_npz, "mc"), "MotionCraft npz, lossless (all 322 values, mask, fps)"),
        "amass": ExportFormat(".npz", partial(_save_npz, "amass"), "AMASS SMPL-X npz, Z up (poses 165, trans, betas)"),
        "beat2": ExportFormat(
            ".npz", partial(_save_npz, "beat2"), "BEAT2 npz, Y up (poses 165, trans, expressions 100)"
        ),
        "bvh": ExportFormat(
            ".bvh",
            _write_bvh,
            "BVH, 55 SMPL-X joints incl. fingers, metres, Y up",
            ("unit", "rotation_order", "ground"),
        ),
        "glb": ExportFormat(
            ".glb",
            partial(_export_gltf, fmt="glb"),
            "glTF binary, animated 55-joint skeleton (+ mannequin mesh)",
            ("mannequin",),
        ),
        "gltf": ExportFormat(
            ".gltf",
            partial(_export_gltf, fmt="gltf"),
            "glTF JSON with embedded buffers, same content as glb",
            ("mannequin",),
        ),
    }
)
_SUFFIX_DEFAULTS: Mapping[str, str] = MappingProxyType(
    {".bvh": "bvh", ".npz": DEFAULT_CONVENTION, ".glb": "glb", ".gltf": "gltf"}
)


def export_format_for(path: str | Path, fmt: str | None = None) -> str:
    """Validate ``fmt``, or infer it from ``path``'s suffix (``.bvh`` -> bvh, ``.npz`` -> amass, ``.glb`` -> glb,
    ``.gltf`` -> gltf) when None."""
    if fmt is None:
        suffix = Path(path).suffix.lower()
        if suffix not in _SUFFIX_DEFAULTS:
            raise ConfigError(
                f"cannot tell the export format from the suffix {suffix or '(none)'!r} of {Path(path).name!r}; "
                f"pass a format: {', '.join(EXPORT_FORMATS)}"
            )
        return _SUFFIX_DEFAULTS[suffix]
    if fmt not in EXPORT_FORMATS:
        raise ConfigError(f"unknown export format {fmt!r}; expected one of {', '.join(EXPORT_FORMATS)}")
    return fmt


def export_motion(
    motion: Motion, path: str | Path, fmt: str | None = None, *, overwrite: bool = False, **options: Any
) -> Path:
    """Write ``motion`` to ``path`` in ``fmt`` (see :data:`EXPORT_FORMATS`; None: from the suffix)."""
    fmt = export_format_for(path, fmt)
    target = EXPORT_FORMATS[fmt]
    unknown = sorted(set(options) - set(target.options))
    if unknown:
        accepted = ", ".join(target.options) or "none"
        raise ConfigError(f"option(s) {', '.join(unknown)} do not apply to {fmt!r} export (accepted: {accepted})")
    path = check_output_path(path, overwrite=overwrite)
    return target.write(motion, path, overwrite=overwrite, **options)
