"""Skeleton previews drawn with matplotlib (Agg canvas, no display or pyplot state).

:class:`PreviewFigure` is the shared frame: one panel per camera with a floor (square patch and 0.5 m
grid, following the subject), the pelvis' ground trajectory up to the current frame, view labels, a
title and a time stamp. :class:`SkeletonRenderer` adds the 54 bones of the posed SMPL-X skeleton, coloured
by side (subject's left blue, right red, midline dark grey), fingers thinner, drawn far to near.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from motioncraft.errors import MotionCraftError
from motioncraft.render.camera import ViewCamera
from motioncraft.skeleton import BONES, JOINT_NAMES

__all__ = ["PreviewFigure", "PreviewScene", "SkeletonRenderer"]

DPI = 100
BACKGROUND = "#f4f1ea"
FLOOR = "#e2ddd2"
GRID = "#c4bcad"
TRAJECTORY = "#6a8caf"
TEXT = "#3b3b3b"
SIDE_COLOURS = {"left": "#2f6db5", "right": "#c2412d", "mid": "#3d3d3d"}
GRID_SPACING = 0.5  # metres
FLOOR_RADIUS = 3.0  # metres around the follow centre


@dataclass(frozen=True, eq=False)
class PreviewScene:
    """Everything a renderer needs: world joints ``(F, 55, 3)``, the 322-dim ``data`` ``(F, 322)``, cameras."""

    data: np.ndarray
    joints: np.ndarray
    fps: float
    floor_y: float
    cameras: Sequence[ViewCamera]
    size: tuple[int, int]
    title: str | None = None

    @property
    def num_frames(self) -> int:
        return int(self.joints.shape[0])

    @property
    def panel_offsets(self) -> list[int]:
        """Left pixel column of each panel (panels split the width evenly, rounded to whole pixels)."""
        width, n = self.size[0], len(self.cameras)
        return [round(i * width / n) for i in range(n)]


def matplotlib_modules():
    """``(Figure, FigureCanvasAgg, LineCollection, Polygon)``, or a :class:`MotionCraftError` naming the extra."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import LineCollection
        from matplotlib.figure import Figure
        from matplotlib.patches import Polygon
    except ImportError:
        raise MotionCraftError("rendering needs matplotlib: pip install 'motioncraft[render]'") from None
    return Figure, FigureCanvasAgg, LineCollection, Polygon


class PreviewFigure:
    """The matplotlib frame shared by the renderers; :meth:`update` then :meth:`to_array` per frame."""

    def __init__(self, scene: PreviewScene, *, draw_floor: bool = True):
        Figure, FigureCanvasAgg, LineCollection, Polygon = matplotlib_modules()
        self.scene = scene
        width, height = scene.size
        self.figure = Figure(figsize=(width / DPI, height / DPI), dpi=DPI, facecolor=BACKGROUND)
        self.canvas = FigureCanvasAgg(self.figure)
        self.line_scale = max(0.5, height / 480)
        font = max(5.0, 11.0 * height / 480)
        self.axes, self._floors, self._grids, self._trails = [], [], [], []
        offsets = [*scene.panel_offsets, width]
        for i, cam in enumerate(scene.cameras):
            ax = self.figure.add_axes((offsets[i] / width, 0.0, (offsets[i + 1] - offsets[i]) / width, 1.0))
            ax.set_xlim(0, cam.width)
            ax.set_ylim(cam.height, 0)
            ax.set_axis_off()
            self.axes.append(ax)
            if draw_floor:
                self._floors.append(ax.add_patch(Polygon(np.zeros((4, 2)), closed=True, color=FLOOR, zorder=0)))
                grid = LineCollection([], colors=GRID, linewidths=0.8 * self.line_scale, zorder=1)
                self._grids.append(ax.add_collection(grid))
            (trail,) = ax.plot([], [], color=TRAJECTORY, lw=1.5 * self.line_scale, alpha=0.8, zorder=2)
            self._trails.append(trail)
            ax.text(0.02, 0.015, cam.name, transform=ax.transAxes, ha="left", va="bottom", color=TEXT, fontsize=font)
        self._clock = self.figure.text(0.99, 0.015, "", ha="right", va="bottom", color=TEXT, fontsize=font)
        if scene.title:
            self.figure.text(0.5, 0.985, scene.title, ha="center", va="top", color=TEXT, fontsize=1.15 * font)
        self._ground = scene.joints[:, 0].copy()
        self._ground[:, 1] = scene.floor_y

    def update(self, frame: int) -> None:
        """Move the floor, grid and trajectory of every panel to ``frame`` and set the clock."""
        scene = self.scene
        for k, cam in enumerate(scene.cameras):
            if self._floors:
                corners, lines = _floor_geometry(cam.centres[frame], scene.floor_y)
                self._floors[k].set_xy(cam.project(corners, frame)[0])
                self._grids[k].set_segments(cam.project(lines, frame)[0])
            trail = cam.project(self._ground[: frame + 1], frame)[0]
            self._trails[k].set_data(trail[:, 0], trail[:, 1])
        self._clock.set_text(f"{frame / scene.fps:5.2f} s")

    def to_array(self) -> np.ndarray:
        """The drawn figure as ``(H, W, 3)`` uint8 RGB, exactly ``scene.size``."""
        self.canvas.draw()
        rgb = np.asarray(self.canvas.buffer_rgba())[..., :3]
        width, height = self.scene.size
        out = np.empty((height, width, 3), dtype=np.uint8)
        out[...] = rgb[-1:, -1:] if rgb.size else 0  # matplotlib may round the canvas by a pixel: pad/crop
        h, w = min(height, rgb.shape[0]), min(width, rgb.shape[1])
        out[:h, :w] = rgb[:h, :w]
        return out


class SkeletonRenderer:
    """Bones of the posed skeleton over :class:`PreviewFigure`; :meth:`frames` yields RGB arrays."""

    def __init__(self, scene: PreviewScene):
        _, _, LineCollection, _ = matplotlib_modules()
        self.scene = scene
        self.preview = PreviewFigure(scene)
        colours, widths = _bone_styles(self.preview.line_scale)
        self._colours, self._widths = np.asarray(colours, dtype=object), np.asarray(widths)
        self._bones = np.asarray(BONES)  # (54, 2) child, parent
        self._collections = []
        for ax in self.preview.axes:
            bones = LineCollection([], capstyle="round", zorder=3)
            self._collections.append(ax.add_collection(bones))

    @property
    def num_frames(self) -> int:
        return self.scene.num_frames

    def frames(self) -> Iterator[np.ndarray]:
        for frame in range(self.num_frames):
            self.draw(frame)
            yield self.preview.to_array()

    def draw(self, frame: int) -> None:
        self.preview.update(frame)
        joints = self.scene.joints[frame]
        for cam, bones in zip(self.scene.cameras, self._collections, strict=True):
            pixels, depth = cam.project(joints, frame)
            segments = pixels[self._bones]  # (54, 2 ends, 2)
            far_first = np.argsort(-depth[self._bones].mean(1), kind="stable")
            bones.set_segments(segments[far_first])
            bones.set_colors(list(self._colours[far_first]))
            bones.set_linewidths(self._widths[far_first])


def _bone_styles(scale: float) -> tuple[list[str], list[float]]:
    colours, widths = [], []
    for child, _ in BONES:
        name = JOINT_NAMES[child]
        side = name.split("_", 1)[0] if name.startswith(("left_", "right_")) else "mid"
        colours.append(SIDE_COLOURS[side])
        widths.append((1.2 if child >= 22 else 3.2) * scale)  # jaw, eyes and fingers thinner
    return colours, widths


def _floor_geometry(centre: np.ndarray, floor_y: float) -> tuple[np.ndarray, np.ndarray]:
    """World floor square ``(4, 3)`` around ``centre`` and grid segments ``(L, 2, 3)`` at fixed world lines."""
    cx, cz = centre[0], centre[2]
    r = FLOOR_RADIUS
    corners = np.array(
        [[cx - r, floor_y, cz - r], [cx + r, floor_y, cz - r], [cx + r, floor_y, cz + r], [cx - r, floor_y, cz + r]]
    )
    xs = np.arange(np.ceil((cx - r) / GRID_SPACING), np.floor((cx + r) / GRID_SPACING) + 1) * GRID_SPACING
    zs = np.arange(np.ceil((cz - r) / GRID_SPACING), np.floor((cz + r) / GRID_SPACING) + 1) * GRID_SPACING
    along_z = np.stack(
        [
            np.stack([xs, np.full_like(xs, floor_y), np.full_like(xs, cz - r)], -1),
            np.stack([xs, np.full_like(xs, floor_y), np.full_like(xs, cz + r)], -1),
        ],
        1,
    )
    along_x = np.stack(
        [
            np.stack([np.full_like(zs, cx - r), np.full_like(zs, floor_y), zs], -1),
            np.stack([np.full_like(zs, cx + r), np.full_like(zs, floor_y), zs], -1),
        ],
        1,
    )
    return corners, np.concatenate([along_z, along_x])
