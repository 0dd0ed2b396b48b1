"""The viewer's HTML: world joint positions in, a self-contained ``<div class="mc-viewer">`` out.

    html = viewer_html(joints, parents, fps)      # <div class="mc-viewer"> + its data (+ the script)
    script = viewer_script()                      # the viewer's JavaScript, for a page's <head>

The snippet carries the joints (float32, base64) and the viewer (``static/motion_viewer.js``, a few kB, no
dependencies) draws the skeleton on a 2D canvas with a perspective camera: drag to orbit, wheel to zoom,
play/pause and a scrub bar. A 2D canvas rather than WebGL keeps it working where WebGL is not available
(headless browsers, remote desktops) and lets the page ship without any third-party 3D library or CDN.
"""

from __future__ import annotations

import base64
import html
import json
import uuid
from collections.abc import Sequence
from functools import cache
from importlib.resources import files
from typing import Any

import numpy as np

__all__ = ["MAX_VIEWER_FRAMES", "viewer_html", "viewer_payload", "viewer_script"]

#: longest motion the viewer embeds at full rate (10 minutes at 30 fps, ~18 MB of joints); callers decimate
#: longer ones in time so that a notebook or page stays responsive
MAX_VIEWER_FRAMES = 18000


@cache
def viewer_script() -> str:
    """The viewer's JavaScript source (defines ``window.MotionCraftViewer`` and mounts every ``.mc-viewer``)."""
    return files("motioncraft.viewer").joinpath("static", "motion_viewer.js").read_text(encoding="utf-8")


def viewer_payload(
    joints: np.ndarray,
    parents: Sequence[int],
    fps: float,
    *,
    sides: Sequence[int] | None = None,
    floor_y: float | None = None,
    yaw: float = 0.0,
    start: int = 0,
) -> dict[str, Any]:
    """The JSON the viewer reads, from world joints ``(F, J, 3)`` (Y up, metres) and each joint's parent (-1:
    root): ``positions`` (base64 float32), ``parents``, ``sides`` (+1 left, -1 right, 0 midline; default all
    0), ``fps``, ``frames``, ``floor_y`` (default: the lowest joint), the frame playback starts at (``start``,
    clamped; a live view starts at its newest chunk) and the initial camera, facing ``yaw`` (radians about +Y)
    from the front."""
    points = np.asarray(joints, dtype=np.float64)
    if points.ndim != 3 or points.shape[0] == 0 or points.shape[2] != 3 or points.shape[1] != len(parents):
        raise ValueError(f"viewer joints must be (F, {len(parents)}, 3) with F >= 1, got {points.shape}")
    if sides is not None and len(sides) != len(parents):
        raise ValueError(f"viewer sides has {len(sides)} entries for {len(parents)} joints")
    low, high = points.reshape(-1, 3).min(0), points.reshape(-1, 3).max(0)
    floor = float(low[1]) if floor_y is None else float(floor_y)
    centre = [(low[0] + high[0]) / 2, floor + 0.9, (low[2] + high[2]) / 2]
    extent = float(max(high[0] - low[0], high[2] - low[2], 1.8))
    return {
        "positions": base64.b64encode(points.astype("<f4").tobytes()).decode("ascii"),
        "parents": [int(p) for p in parents],
        "sides": [int(s) for s in sides] if sides is not None else [0] * len(parents),
        "fps": float(fps),
        "frames": int(points.shape[0]),
        "start": max(0, min(int(start), int(points.shape[0]) - 1)),
        "floor_y": floor,
        "center": [float(v) for v in centre],
        "distance": 1.6 * extent + 1.5,
        "yaw": float(yaw) + 0.5,
    }


def viewer_html(
    joints: np.ndarray,
    parents: Sequence[int],
    fps: float,
    *,
    sides: Sequence[int] | None = None,
    floor_y: float | None = None,
    yaw: float = 0.0,
    start: int = 0,
    height: int = 420,
    include_script: bool = True,
    title: str | None = None,
) -> str:
    """A self-contained ``<div class="mc-viewer">`` for the joints (:func:`viewer_payload` in its ``data-motion``
    attribute); with ``include_script`` the viewer's script follows it (notebooks); pages that load
    :func:`viewer_script` once in their head pass ``False``."""
    data = viewer_payload(joints, parents, fps, sides=sides, floor_y=floor_y, yaw=yaw, start=start)
    payload = html.escape(json.dumps(data, separators=(",", ":")), quote=True)
    element = f"mc-viewer-{uuid.uuid4().hex[:12]}"
    caption = f'<span class="mc-title">{html.escape(title)}</span>' if title else ""
    button = (
        "padding:2px 10px;border:1px solid #bbb;border-radius:4px;background:#fff;cursor:pointer;"
        "font:14px sans-serif;color:#222"
    )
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
