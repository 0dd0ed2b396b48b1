"""The in-browser 3D view of a motion: an HTML snippet for web pages and notebooks, no network needed.

    html = viewer_html(motion)                    # <div class="mc-viewer"> + its data (+ the script)
    script = viewer_script()                      # the viewer's JavaScript, for a page's <head>

The snippet carries the motion's world joint positions (forward kinematics here, float32, base64) and the
viewer (``static/motion_viewer.js``, a few kB, no dependencies) draws the skeleton with fingers on a 2D
canvas with a perspective camera: drag to orbit, wheel to zoom, play/pause and a scrub bar. A 2D canvas
rather than WebGL keeps it working where WebGL is not available (headless browsers, remote desktops) and
lets the page ship without any third-party 3D library or CDN.
"""

from __future__ import annotations

import base64
import html
import json
import math
import uuid
from functools import cache
from importlib.resources import files
from typing import Any

import numpy as np
import torch

from motioncraft.motion.motion import Motion

__all__ = ["MAX_VIEWER_FRAMES", "notebook_html", "show_motion", "viewer_html", "viewer_payload", "viewer_script"]

#: longest motion the viewer embeds at full rate (10 minutes at 30 fps, ~18 MB of joints); longer ones are
#: decimated in time so that a notebook or page stays responsive
MAX_VIEWER_FRAMES = 18000


@cache
def viewer_script() -> str:
    """The viewer's JavaScript source (defines ``window.MotionCraftViewer`` and mounts every ``.mc-viewer``)."""
    return files("motioncraft.render").joinpath("static", "motion_viewer.js").read_text(encoding="utf-8")


def viewer_payload(motion: Motion) -> dict[str, Any]:
    """The JSON the viewer reads: world joints ``positions`` (base64 float32 ``F x 55 x 3``), ``parents``,
    ``sides`` (+1 left, -1 right, 0 midline), ``fps``, ``frames``, ``floor_y`` and the initial camera."""
    from motioncraft.export.bvh import sole_floor_height
    from motioncraft.skeleton import JOINT_NAMES, PARENTS, joint_positions

    motion = motion.to("cpu")
    step = max(1, math.ceil(motion.num_frames / MAX_VIEWER_FRAMES))
    data = motion.data.detach().to(torch.float64)[::step]
    joints = joint_positions(data)
    floor = sole_floor_height(data, joints)
    points = joints.numpy()
    low, high = points.reshape(-1, 3).min(0), points.reshape(-1, 3).max(0)
    centre = [(low[0] + high[0]) / 2, floor + 0.9, (low[2] + high[2]) / 2]
    extent = float(max(high[0] - low[0], high[2] - low[2], 1.8))
    facing = _facing(data[0, :3])
    return {
        "positions": base64.b64encode(points.astype("<f4").tobytes()).decode("ascii"),
        "parents": list(PARENTS),
        "sides": [1 if n.startswith("left_") else -1 if n.startswith("right_") else 0 for n in JOINT_NAMES],
        "fps": motion.fps / step,
        "frames": int(points.shape[0]),
        "floor_y": float(floor),
        "center": [float(v) for v in centre],
        "distance": 1.6 * extent + 1.5,
        "yaw": facing + 0.5,
    }


def viewer_html(motion: Motion, *, height: int = 420, include_script: bool = True, title: str | None = None) -> str:
    """A self-contained ``<div class="mc-viewer">`` for ``motion`` (its data in the ``data-motion`` attribute);
    with ``include_script`` the viewer's script follows it (notebooks); pages that load :func:`viewer_script`
    once in their head pass ``False``."""
    payload = html.escape(json.dumps(viewer_payload(motion), separators=(",", ":")), quote=True)
    element = f"mc-viewer-{uuid.uuid4().hex[:12]}"
    caption = f'<span class="mc-title">{html.escape(title)}</span>' if title else ""
    button = ("padding:2px 10px;border:1px solid #bbb;border-radius:4px;background:#fff;cursor:pointer;"
              "font:14px sans-serif;color:#222")
    parts = [
        f'<div class="mc-viewer" id="{element}" tabindex="0" data-motion="{payload}" '
        'style="font:13px sans-serif;color:#222;max-width:100%;outline:none">',
        f'<canvas class="mc-canvas" style="width:100%;height:{int(height)}px;display:block;border-radius:6px;'
        'touch-action:none;cursor:grab" aria-label="3D view of the motion: drag to orbit"></canvas>',
        '<div style="display:flex;align-items:center;gap:8px;margin-top:6px">',
        f'<button type="button" class="mc-play" style="{button}" aria-label="pause">❚❚</button>',
        '<input type="range" class="mc-scrub" min="0" max="0" step="1" value="0" style="flex:1" aria-label="frame">',
        '<span class="mc-time" style="min-width:9em;text-align:right;font-variant-numeric:tabular-nums"></span>',
        f'<button type="button" class="mc-zoom" data-zoom="in" style="{button}" aria-label="zoom in">+</button>',
        f'<button type="button" class="mc-zoom" data-zoom="out" style="{button}" aria-label="zoom out">−</button>',
        caption,
        "</div>",
        "</div>",
    ]
    if include_script:
        parts.append(f"<script>{viewer_script()}</script>")
    return "".join(parts)


def notebook_html(motion: Motion, *, video: bool = False, audio: Any = None, height: int = 420) -> str:
    """The 3D view and, with ``video``, an embedded MP4 preview (base64) of ``motion``."""
    parts = [viewer_html(motion, height=height)]
    if video:
        import tempfile
        from pathlib import Path

        from motioncraft.render import render_motion

        with tempfile.TemporaryDirectory(prefix="motioncraft-show-") as tmp:
            clip = render_motion(motion, Path(tmp) / "motion.mp4", audio=audio, size=(640, 360))
            encoded = base64.b64encode(clip.read_bytes()).decode("ascii")
        parts.append(f'<video controls style="max-width:100%;margin-top:8px" src="data:video/mp4;base64,{encoded}">'
                     "</video>")
    return "".join(parts)


def show_motion(motion: Motion, *, video: bool = False, audio: Any = None, height: int = 420) -> None:
    """Display :func:`notebook_html` in the running notebook (IPython)."""
    try:
        from IPython.display import HTML, display
    except ImportError:
        from motioncraft.errors import MotionCraftError

        raise MotionCraftError(
            "Motion.show() needs IPython (run it in Jupyter); use motion.render(...) to get an MP4"
        ) from None
    display(HTML(notebook_html(motion, video=video, audio=audio, height=height)))


def _facing(root_orient: torch.Tensor) -> float:
    """Yaw (radians about +Y) of the body's forward axis +Z at the first frame, so the camera starts in front."""
    from motioncraft.geometry.rotations import axis_angle_to_matrix

    forward = axis_angle_to_matrix(root_orient).numpy() @ np.array([0.0, 0.0, 1.0])
    return float(math.atan2(forward[0], forward[2]))
