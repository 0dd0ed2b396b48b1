"""MotionCraft: whole-body motion generation from text, speech and music.

Importing the package is cheap: heavy submodules (torch models, Lightning) load on first use.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from motioncraft._lazy import lazy_exports

__version__ = "0.1.0"

# a Motion is a data object; writing, rendering and showing one are functions that take it (ARCHITECTURE.md)
_LAZY = {
    "MotionCraftError": "motioncraft.errors",
    "Motion": "motioncraft.motion.motion",
    "MotionCraft": "motioncraft.generation.pipeline",
    "load": "motioncraft.generation.pipeline",
    "load_motion": "motioncraft.motion.smplx_io",
    "cleanup_feet": "motioncraft.motion.cleanup",
    "cleanup_floor": "motioncraft.motion.cleanup",
    "cleanup_smooth": "motioncraft.motion.cleanup",
    "export_motion": "motioncraft.export",
    "render_motion": "motioncraft.render",
    "show_motion": "motioncraft.render.notebook",
}

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.errors import MotionCraftError  # noqa: F401
    from motioncraft.export import export_motion  # noqa: F401
    from motioncraft.generation.pipeline import MotionCraft, load  # noqa: F401
    from motioncraft.motion.cleanup import cleanup_feet, cleanup_floor, cleanup_smooth  # noqa: F401
    from motioncraft.motion.motion import Motion  # noqa: F401
    from motioncraft.motion.smplx_io import load_motion  # noqa: F401
    from motioncraft.render import render_motion  # noqa: F401
    from motioncraft.render.notebook import show_motion  # noqa: F401


__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
