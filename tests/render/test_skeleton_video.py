"""The matplotlib preview frame: exact pixel size, panels, title and clock."""

from __future__ import annotations

import numpy as np
import pytest

from motioncraft.render import build_scene
from motioncraft.render.skeleton_video import PreviewFigure, SkeletonRenderer


@pytest.mark.parametrize("size", [(161, 91), (300, 100), (854, 480)])
def test_frames_have_exactly_the_requested_size(motion, size):
    scene = build_scene(motion, views=("front", "side", "left"), size=size)
    frame = next(SkeletonRenderer(scene).frames())
    assert frame.shape == (size[1], size[0], 3) and frame.dtype == np.uint8
    assert [cam.width for cam in scene.cameras] == np.diff([*scene.panel_offsets, size[0]]).tolist()


def test_title_and_clock_are_drawn(motion):
    plain = PreviewFigure(build_scene(motion, views=("front",), size=(200, 120)))
    titled = PreviewFigure(build_scene(motion, views=("front",), size=(200, 120), title="hello"))
    plain.update(0)
    titled.update(0)
    top = slice(0, 20)
    assert np.abs(titled.to_array()[top].astype(int) - plain.to_array()[top].astype(int)).sum() > 0
    first = plain.to_array()
    plain.update(19)
    bottom_right = (slice(100, 120), slice(150, 200))
    assert np.abs(plain.to_array()[bottom_right].astype(int) - first[bottom_right].astype(int)).sum() > 0
