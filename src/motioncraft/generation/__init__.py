"""Generation: the MotionCraft pipeline, prompt timelines and long-sequence outpainting."""

from motioncraft.generation.pipeline import DEFAULT_TEXT_SECONDS, MotionCraft, load
from motioncraft.generation.timeline import Segment, build_timeline, read_timeline
from motioncraft.generation.windows import Window, plan_windows

__all__ = [
    "DEFAULT_TEXT_SECONDS",
    "MotionCraft",
    "Segment",
    "Window",
    "build_timeline",
    "load",
    "plan_windows",
    "read_timeline",
]
