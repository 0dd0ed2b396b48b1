"""Orthographic preview cameras: named views relative to the subject, a smoothed follow centre, pixel projection.

World frame: the motion's (SMPL-X) frame, +Y up. A view is named relative to the way the subject faces in
the first frame, so ``front`` always shows the face whatever the motion's heading:

* ``front``: the camera in front of the subject looking back at it (the subject's left is on screen right);
* ``back``: behind it; ``right`` (alias ``side``): at its right flank, so walking forward moves right on
  screen; ``left``: at its left flank.

Every camera looks down by :data:`ELEVATION_DEG` so the floor grid is visible, follows the pelvis' ground
position smoothed over about a second, and keeps one scale (pixels per metre) for the whole clip, chosen so
that every frame's joints fit in the panel.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from motioncraft.errors import ConfigError

__all__ = ["ELEVATION_DEG", "VIEWS", "ViewCamera", "heading", "plan_cameras"]

#: View name -> camera look direction in the subject's frame, as (forward, left) components.
VIEWS: Mapping[str, tuple[float, float]] = MappingProxyType(
    {"front": (-1.0, 0.0), "back": (1.0, 0.0), "right": (0.0, 1.0), "side": (0.0, 1.0), "left": (0.0, -1.0)}
)
ELEVATION_DEG = 12.0
#: Fraction of the panel left free around the motion's extent.
MARGIN = 0.12
#: Metres added around the joints' extent for the body surface (the crown is 0.15 m above the head joint).
BODY_PADDING = 0.16
#: Smallest world extent (metres) a panel shows, so a still pose is not blown up.
MIN_EXTENT = 1.2
#: Follow-centre smoothing window, seconds.
SMOOTHING_SECONDS = 1.0
_UP = np.array([0.0, 1.0, 0.0])


@dataclass(frozen=True, eq=False)
class ViewCamera:
    """An orthographic camera for one panel: axes, per-frame centres ``(F, 3)``, pixels per metre, panel size."""

    name: str
    right: np.ndarray  # (3,) world direction of screen +x
    up: np.ndarray  # (3,) world direction of screen up
    forward: np.ndarray  # (3,) viewing direction (into the screen)
    centres: np.ndarray  # (F, 3) world point at the panel centre
    scale: float  # pixels per metre
    width: int
    height: int

    def project(self, points: np.ndarray, frame: int) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates ``(..., 2)`` (x right, y down, pixel centres at +0.5) and depth ``(...)`` in metres."""
        rel = np.asarray(points, dtype=np.float64) - self.centres[frame]
        px = self.width / 2 + self.scale * (rel @ self.right)
        py = self.height / 2 - self.scale * (rel @ self.up)
        return np.stack([px, py], axis=-1), rel @ self.forward

    def floor_hits(self, frame: int, floor_y: float) -> tuple[np.ndarray, np.ndarray]:
        """Where each pixel's ray meets the plane ``y = floor_y``: world ``(H, W, 2)`` (x, z) and depth ``(H, W)``.

        Orthographic rays are parallel, so the hit point is affine in the pixel coordinates: it is built
        from one row and one column instead of a ray per pixel.
        """
        xs = ((np.arange(self.width) + 0.5 - self.width / 2) / self.scale)[:, None]  # (W, 1) along right
        ys = ((self.height / 2 - (np.arange(self.height) + 0.5)) / self.scale)[:, None]  # (H, 1) along up
        fy = self.forward[1]  # < 0: the camera looks down
        # origin o = c + y*up + x*right, depth t = (floor_y - o_y) / fy, hit = o + t * forward
        col_depth = -(xs[:, 0] * self.right[1]) / fy
        row_depth = (floor_y - self.centres[frame, 1] - ys[:, 0] * self.up[1]) / fy
        depth = row_depth[:, None] + col_depth[None, :]
        cols = xs * self.right[[0, 2]] + col_depth[:, None] * self.forward[[0, 2]]  # (W, 2)
        rows = self.centres[frame, [0, 2]] + ys * self.up[[0, 2]] + row_depth[:, None] * self.forward[[0, 2]]
        return rows[:, None, :] + cols[None, :, :], depth


def heading(root_rotation: np.ndarray) -> np.ndarray:
    """Unit horizontal direction ``(3,)`` the body faces for a root rotation matrix ``(3, 3)`` (+Z if upright-less)."""
    forward = root_rotation @ np.array([0.0, 0.0, 1.0])
    forward[1] = 0.0
    norm = np.linalg.norm(forward)
    return forward / norm if norm > 1e-6 else np.array([0.0, 0.0, 1.0])


def plan_cameras(
    joints: np.ndarray,
    views: Sequence[str],
    panel_sizes: Sequence[tuple[int, int]],
    *,
    facing: np.ndarray,
    floor_y: float,
    fps: float,
) -> list[ViewCamera]:
    """One camera per view for joint positions ``(F, J, 3)``; ``facing`` is the subject's initial heading."""
    unknown = [v for v in views if v not in VIEWS]
    if unknown or not views:
        raise ConfigError(f"unknown view(s) {', '.join(map(repr, unknown)) or '(none)'}; expected {', '.join(VIEWS)}")
    joints = np.asarray(joints, dtype=np.float64)
    centres = _follow_centres(joints[:, 0], floor_y, fps)
    left = np.cross(_UP, facing)
    elevation = math.radians(ELEVATION_DEG)
    cameras = []
    for name, (w, h) in zip(views, panel_sizes, strict=True):
        a, b = VIEWS[name]
        look = a * facing + b * left
        forward = math.cos(elevation) * look - math.sin(elevation) * _UP
        right = np.cross(forward, _UP)
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        rel = joints - centres[:, None, :]
        sx, sy = rel @ right, rel @ up
        # joints are inside the body: pad by the body's surface (crown above the head joint, hands, feet)
        lo_x, hi_x = sx.min() - BODY_PADDING, sx.max() + BODY_PADDING
        lo_y, hi_y = min(sy.min() - BODY_PADDING, 0.0), sy.max() + BODY_PADDING  # centres lie on the floor
        scale = (1 - MARGIN) * min(w / max(hi_x - lo_x, MIN_EXTENT), h / max(hi_y - lo_y, MIN_EXTENT))
        # shift the centre so the extent sits in the middle of the panel
        mid = 0.5 * (hi_x + lo_x) * right + 0.5 * (hi_y + lo_y) * up
        cameras.append(ViewCamera(name, right, up, forward, centres + mid, float(scale), int(w), int(h)))
    return cameras


def _follow_centres(pelvis: np.ndarray, floor_y: float, fps: float) -> np.ndarray:
    """Pelvis ground track ``(F, 3)`` smoothed by a moving average (edges padded with the end values)."""
    track = np.array(pelvis, dtype=np.float64)
    track[:, 1] = floor_y
    window = max(1, int(round(SMOOTHING_SECONDS * fps)) | 1)  # odd, so the average is centred
    if window > 1 and len(track) > 1:
        pad = window // 2
        padded = np.pad(track, ((pad, pad), (0, 0)), mode="edge")
        kernel = np.ones(window) / window
        track = np.stack([np.convolve(padded[:, k], kernel, mode="valid") for k in range(3)], axis=1)
    return track
