"""A motion in a running notebook: the 3D view (:mod:`motioncraft.motion.display`) and an optional MP4 preview."""

from __future__ import annotations

import base64
import tempfile
from pathlib import Path
from typing import Any

from motioncraft.errors import MotionCraftError
from motioncraft.motion.display import motion_viewer_html
from motioncraft.motion.motion import Motion

__all__ = ["notebook_html", "show_motion"]


def notebook_html(motion: Motion, *, video: bool = False, audio: Any = None, height: int = 420) -> str:
    """The 3D view and, with ``video``, an embedded MP4 preview (base64) of ``motion``."""
    parts = [motion_viewer_html(motion, height=height)]
    if video:
        from motioncraft.render import render_motion

        with tempfile.TemporaryDirectory(prefix="motioncraft-show-") as tmp:
            clip = render_motion(motion, Path(tmp) / "motion.mp4", audio=audio, size=(640, 360))
            encoded = base64.b64encode(clip.read_bytes()).decode("ascii")
        parts.append(
            f'<video controls style="max-width:100%;margin-top:8px" src="data:video/mp4;base64,{encoded}"></video>'
        )
    return "".join(parts)


def show_motion(motion: Motion, *, video: bool = False, audio: Any = None, height: int = 420) -> None:
    """Display ``motion`` in the running notebook (IPython): the 3D view and, with ``video=True``, also an MP4
    preview (``audio``: a sound file or ``(samples, rate)`` muxed into it)."""
    try:
        from IPython.display import HTML, display
    except ImportError:
        raise MotionCraftError(
            "show_motion() needs IPython (run it in Jupyter); use motioncraft.render_motion(...) to get an MP4"
        ) from None
    display(HTML(notebook_html(motion, video=video, audio=audio, height=height)))
