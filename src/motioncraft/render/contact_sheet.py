"""Contact sheets: a few frames of each motion side by side, one row per motion, in one PNG.

    render_contact_sheet([("text: a person walks", motion), ("speech", talk)], "sheet.png")

Each row shows ``frames`` evenly spaced frames (first to last, with their time) drawn by the skeleton renderer
as its videos are (a camera following the pelvis at one scale per clip, the world-fixed 0.5 m floor grid and
the pelvis trail up to the frame), then the root's path seen from above (the subject's initial facing up, 0.5 m
grid), labelled with the distance travelled (start to end on the ground) and the length of the path. The
top-down panel is what answers "does it travel": a fixed side camera over a 4 m walk shrinks the body to a
few dozen pixels, while the path at its own scale shows travel and shaking at once (a root that jitters in
place is a scribble with a long path and no travel).
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from motioncraft.errors import ConfigError
from motioncraft.io.atomic import atomic_write_bytes, check_output_path
from motioncraft.motion.layout import SLICES
from motioncraft.motion.motion import Motion
from motioncraft.render.skeleton_video import (
    BACKGROUND,
    DPI,
    GRID,
    GRID_SPACING,
    TEXT,
    TRAJECTORY,
    SkeletonRenderer,
    matplotlib_modules,
)

__all__ = ["DEFAULT_FRAMES", "DEFAULT_PANEL", "render_contact_sheet", "root_path", "sheet_frames"]

DEFAULT_FRAMES = 6
#: width, height of one frame panel in pixels
DEFAULT_PANEL = (150, 190)
#: smallest ground extent (metres) of the top-down panel, so that a body standing still is not blown up
PATH_MIN_EXTENT = 2.0
TITLE_HEIGHT = 20  # pixels above each row


def sheet_frames(num_frames: int, count: int = DEFAULT_FRAMES) -> list[int]:
    """``count`` frame indices evenly spaced from the first to the last frame (fewer for very short motions)."""
    if num_frames < 1:
        raise ValueError("a contact sheet needs motions with at least one frame")
    return sorted({round(i * (num_frames - 1) / max(count - 1, 1)) for i in range(count)})


def render_contact_sheet(
    rows: Sequence[tuple[str, Motion]],
    out_path: str | Path,
    *,
    frames: int = DEFAULT_FRAMES,
    panel: tuple[int, int] = DEFAULT_PANEL,
    view: str = "side",
    overwrite: bool = False,
) -> Path:
    """Write a PNG contact sheet of ``rows`` (``(title, motion)`` pairs) to ``out_path`` atomically; returns it.

    ``frames`` panels per row from ``view`` (see :data:`motioncraft.render.VIEWS`; ``side`` shows walking
    forward as motion to the right), each ``panel`` pixels, then the top-down root path.
    """
    from motioncraft.render import build_scene

    if not rows:
        raise ConfigError("a contact sheet needs at least one motion")
    if isinstance(frames, bool) or not isinstance(frames, int) or not 1 <= frames <= 24:
        raise ConfigError(f"frames must be an integer from 1 to 24, got {frames!r}")
    width, height = (int(v) for v in panel)
    if width < 48 or height < 48:
        raise ConfigError(f"panel {width}x{height} is too small (48 pixels a side at least)")
    out_path = check_output_path(out_path, overwrite=overwrite)
    if out_path.suffix.lower() != ".png":
        raise ConfigError(f"a contact sheet is a .png file, got {out_path.name!r}", path=out_path)
    Figure, FigureCanvasAgg, _, _ = matplotlib_modules()

    path_size = height  # the top-down panel is square
    sheet_w = frames * width + path_size
    row_h = TITLE_HEIGHT + height
    figure = Figure(figsize=(sheet_w / DPI, len(rows) * row_h / DPI), dpi=DPI, facecolor=BACKGROUND)
    canvas = FigureCanvasAgg(figure)
    sheet_h = len(rows) * row_h

    def box(x: int, y: int, w: int, h: int) -> tuple[float, float, float, float]:
        """Figure coordinates of a pixel box whose top-left corner is ``(x, y)``."""
        return (x / sheet_w, 1 - (y + h) / sheet_h, w / sheet_w, h / sheet_h)

    for r, (title, motion) in enumerate(rows):
        top = r * row_h
        figure.text(4 / sheet_w, 1 - (top + TITLE_HEIGHT / 2) / sheet_h, f"{title}  ({view} view)", ha="left",
                    va="center", color=TEXT, fontsize=9)  # fmt: skip
        motion = motion.to("cpu")
        scene = build_scene(motion, views=(view,), size=(width, height))
        renderer = SkeletonRenderer(scene)
        for label in renderer.preview.axes[0].texts:  # the view's name: one per row is enough (in the title)
            label.set_visible(False)
        for k, frame in enumerate(sheet_frames(scene.num_frames, frames)):
            renderer.draw(frame)
            ax = figure.add_axes(box(k * width, top + TITLE_HEIGHT, width, height))
            ax.imshow(renderer.preview.to_array(), interpolation="nearest")
            ax.set_axis_off()
        _draw_path(figure.add_axes(box(frames * width, top + TITLE_HEIGHT, path_size, height)), motion)

    buffer = io.BytesIO()
    canvas.print_png(buffer)
    return atomic_write_bytes(out_path, buffer.getvalue(), overwrite=overwrite)


def root_path(motion: Motion) -> tuple[np.ndarray, float, float]:
    """The root's ground path as seen from above, ``(F, 2)`` metres from the start with the subject's initial
    facing along +y and its right along +x, the distance travelled (start to end) and the path's length."""
    from motioncraft.geometry.rotations import axis_angle_to_matrix
    from motioncraft.render.camera import heading

    data = motion.data.detach().to("cpu", torch.float64)
    trans = data[:, SLICES["trans"]].numpy()
    forward = heading(axis_angle_to_matrix(data[0, SLICES["root_orient"]]).numpy())
    left = np.cross([0.0, 1.0, 0.0], forward)
    ground = trans - trans[0]
    xy = np.stack([-(ground @ left), ground @ forward], axis=1)
    travel = float(np.linalg.norm(ground[-1, [0, 2]]))
    path = float(np.linalg.norm(np.diff(trans, axis=0), axis=1).sum())
    return xy, travel, path


def _draw_path(ax, motion: Motion) -> None:
    """:func:`root_path` on a 0.5 m grid: start ring, end dot, travel and path length."""
    xy, travel, path = root_path(motion)
    lo, hi = xy.min(0), xy.max(0)
    half = max(PATH_MIN_EXTENT, float((hi - lo).max()) * 1.5) / 2  # room for the labels
    mid = (lo + hi) / 2
    ax.set_facecolor(BACKGROUND)
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_aspect("equal")
    for value in np.arange(np.ceil((mid[0] - half) / GRID_SPACING), np.floor((mid[0] + half) / GRID_SPACING) + 1):
        ax.axvline(value * GRID_SPACING, color=GRID, lw=0.6, zorder=0)
    for value in np.arange(np.ceil((mid[1] - half) / GRID_SPACING), np.floor((mid[1] + half) / GRID_SPACING) + 1):
        ax.axhline(value * GRID_SPACING, color=GRID, lw=0.6, zorder=0)
    ax.plot(xy[:, 0], xy[:, 1], color=TRAJECTORY, lw=1.0, zorder=2)
    ax.plot(*xy[0], "o", mfc="none", mec=TEXT, ms=6, zorder=3)
    ax.plot(*xy[-1], "o", color=TEXT, ms=3.5, zorder=3)
    ax.text(
        0.04,
        0.97,
        "root from above (○ start, ● end)",
        transform=ax.transAxes,
        ha="left",
        va="top",
        color=TEXT,
        fontsize=7,
    )
    ax.text(0.04, 0.03, f"travel {travel:.2f} m\npath {path:.2f} m", transform=ax.transAxes, ha="left",
            va="bottom", color=TEXT, fontsize=7)  # fmt: skip
    ax.set_xticks([])
    ax.set_yticks([])
    for spine in ax.spines.values():
        spine.set_color(GRID)
