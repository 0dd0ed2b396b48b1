"""Preview videos of motions: MP4 (with sound) or GIF, skeleton or wooden-mannequin style, several views.

    render_motion(motion, "clip.mp4", audio="speech.wav")
    render_motion(motion, "clip.gif", style="mannequin", views=("front",), size=(320, 240))

Views, framing and camera conventions: :mod:`motioncraft.render.camera`; styles:
:mod:`~motioncraft.render.skeleton_video` and :mod:`~motioncraft.render.mannequin_video`; encoding:
:mod:`~motioncraft.render.video`. Needs the ``render`` extra (matplotlib, imageio, imageio-ffmpeg).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Protocol

import numpy as np
import torch

from motioncraft.errors import ConfigError
from motioncraft.geometry.rotations import axis_angle_to_matrix
from motioncraft.io import check_output_path
from motioncraft.motion.motion import Motion
from motioncraft.render.camera import VIEWS, heading, plan_cameras
from motioncraft.render.skeleton_video import PreviewScene, SkeletonRenderer
from motioncraft.render.video import (
    VIDEO_FORMATS,
    AudioInput,
    VideoInfo,
    check_size,
    encode_video,
    gif_fps,
    prepare_audio,
    probe_video,
    video_format_for,
)
from motioncraft.skeleton import joint_positions, sole_floor_height

__all__ = [
    "DEFAULT_SIZE",
    "RENDER_STYLES",
    "VIDEO_FORMATS",
    "VIEWS",
    "VideoInfo",
    "build_scene",
    "probe_video",
    "render_motion",
]

DEFAULT_SIZE = (854, 480)
#: Longest clip rendered without ``max_seconds`` raised (previews, not feature films).
MAX_SECONDS = 15 * 60.0


class Renderer(Protocol):
    @property
    def num_frames(self) -> int: ...

    def frames(self) -> Iterator[np.ndarray]: ...


def _mannequin(scene: PreviewScene) -> Renderer:
    from motioncraft.render.mannequin_video import MannequinRenderer

    return MannequinRenderer(scene)


#: Style name -> renderer factory ``(scene) -> object with num_frames and frames()``.
RENDER_STYLES: Mapping[str, Callable[[PreviewScene], Renderer]] = MappingProxyType(
    {"skeleton": SkeletonRenderer, "mannequin": _mannequin}
)


def render_motion(
    motion: Motion,
    out_path: str | Path,
    *,
    fmt: str | None = None,
    views: Sequence[str] = ("front", "side"),
    style: str = "skeleton",
    audio: AudioInput | None = None,
    fps: float | None = None,
    size: tuple[int, int] = DEFAULT_SIZE,
    title: str | None = None,
    progress: bool = False,
    overwrite: bool = False,
    max_seconds: float = MAX_SECONDS,
) -> Path:
    """Render ``motion`` to an MP4 or GIF preview at ``out_path`` (written atomically); returns the path.

    ``fmt``: ``"mp4"``/``"gif"`` (None: from the suffix). ``views``: panels side by side, see
    :data:`VIEWS`. ``audio``: a sound file or ``(samples, rate)``, trimmed/padded to the video and muxed
    as AAC (MP4 only). ``fps``: output rate (the motion is resampled by slerp); None keeps the motion's
    rate for MP4 and uses :func:`~motioncraft.render.video.gif_fps` for GIF. ``size``: ``(W, H)`` pixels.
    Every argument and the audio are checked before anything is drawn.
    """
    fmt = video_format_for(out_path, fmt)
    if style not in RENDER_STYLES:
        raise ConfigError(f"unknown render style {style!r}; expected one of {', '.join(RENDER_STYLES)}")
    out_path = check_output_path(out_path, overwrite=overwrite)
    size = check_size(size, fmt)
    if fps is not None and (isinstance(fps, bool) or not math.isfinite(fps) or not 1 <= fps <= 240):
        raise ConfigError(f"fps must be between 1 and 240, got {fps!r}")
    out_fps = float(fps) if fps is not None else (gif_fps(motion.fps) if fmt == "gif" else motion.fps)
    if motion.seconds > max_seconds:
        raise ConfigError(f"the motion lasts {motion.seconds:.0f} s, over the {max_seconds:g} s preview limit")
    if audio is not None and fmt != "mp4":
        raise ConfigError(f"{fmt} files cannot carry sound; write an .mp4 to include the audio")
    motion = motion.to("cpu")
    if not math.isclose(out_fps, motion.fps, rel_tol=1e-9):
        motion = motion.resample(out_fps)
    samples = None if audio is None else prepare_audio(audio, motion.seconds)
    scene = build_scene(motion, views=views, size=size, title=title)
    renderer = RENDER_STYLES[style](scene)
    frames = renderer.frames()
    if progress:
        from motioncraft.data.progress import progress_iter

        frames = progress_iter(frames, total=renderer.num_frames, description=f"rendering {out_path.name}")
    return encode_video(frames, out_path, fps=out_fps, size=scene.size, fmt=fmt, audio=samples, overwrite=overwrite)


def build_scene(
    motion: Motion,
    *,
    views: Sequence[str] = ("front", "side"),
    size: tuple[int, int] = DEFAULT_SIZE,
    title: str | None = None,
) -> PreviewScene:
    """Pose the motion (forward kinematics), estimate the floor under the soles and plan one camera per view."""
    views = tuple(views)
    width, height = _check_size(size, len(views) or 1)
    data = motion.data.detach().to("cpu", torch.float64)
    joints = joint_positions(data)
    floor_y = sole_floor_height(data, joints)
    facing = heading(axis_angle_to_matrix(data[0, :3]).numpy())
    offsets = [round(i * width / max(len(views), 1)) for i in range(len(views))] + [width]
    panels = [(offsets[i + 1] - offsets[i], height) for i in range(len(views))]
    cameras = plan_cameras(joints.numpy(), views, panels, facing=facing, floor_y=floor_y, fps=motion.fps)
    return PreviewScene(data.numpy(), joints.numpy(), motion.fps, floor_y, cameras, (width, height), title)


def _check_size(size: tuple[int, int], num_views: int) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in size)
    except (TypeError, ValueError):
        raise ConfigError(f"size must be (width, height) in pixels, got {size!r}") from None
    if width < 16 * num_views or height < 16:
        raise ConfigError(f"size {width}x{height} is too small for {num_views} view(s) (16 pixels a panel at least)")
    return width, height
