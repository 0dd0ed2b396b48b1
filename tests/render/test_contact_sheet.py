"""Contact sheets: the PNG's layout, the top-down root path it labels, and the output policy."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from motioncraft.errors import ConfigError, MotionCraftError
from motioncraft.geometry.rotations import axis_angle_to_matrix
from motioncraft.motion.layout import SLICES
from motioncraft.motion.motion import Motion
from motioncraft.render.contact_sheet import TITLE_HEIGHT, render_contact_sheet, root_path, sheet_frames

pytest.importorskip("matplotlib")


def test_frames_are_evenly_spaced_first_to_last():
    assert sheet_frames(11, 6) == [0, 2, 4, 6, 8, 10]
    assert sheet_frames(3, 6) == [0, 1, 2]  # shorter than the row: every frame once
    assert sheet_frames(1, 6) == [0] and sheet_frames(50, 1) == [0]


def test_the_sheet_is_one_png_row_per_motion(tmp_path, make_motion):
    import matplotlib.image

    rows = [("walk", make_motion(20)), ("still", Motion(torch.zeros(12, 322)))]
    path = render_contact_sheet(rows, tmp_path / "sheet.png", frames=3, panel=(64, 80))
    image = matplotlib.image.imread(path)
    assert image.shape[:2] == (2 * (TITLE_HEIGHT + 80), 3 * 64 + 80)
    assert image[..., :3].std() > 0.05  # something is drawn
    with pytest.raises(MotionCraftError, match="exists"):
        render_contact_sheet(rows, path)
    render_contact_sheet(rows[:1], path, frames=2, panel=(64, 80), overwrite=True)
    assert matplotlib.image.imread(path).shape[:2] == (TITLE_HEIGHT + 80, 2 * 64 + 80)


def test_the_root_path_is_drawn_in_the_subjects_initial_frame():
    frames = 61
    data = torch.zeros(frames, 322, dtype=torch.float64)
    data[:, SLICES["root_orient"]] = torch.tensor([0.0, math.pi / 2, 0.0], dtype=torch.float64)  # facing +x
    forward = axis_angle_to_matrix(data[0, :3]) @ torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
    assert forward.tolist() == pytest.approx([1.0, 0.0, 0.0], abs=1e-12)
    t = torch.arange(frames, dtype=torch.float64) / 30
    data[:, SLICES["trans"].start] = 1.0 * t  # forward, 2 m
    data[30:, SLICES["trans"].start + 2] = 0.5  # and a half-metre sidestep to its right (+z: facing +x, left is -z)
    # motions are float32: positions of ~2 m carry ~2e-7 m of rounding, a 60-step path ~1e-5 relative
    xy, travel, path = root_path(Motion(data.float()))
    assert xy[0].tolist() == pytest.approx([0.0, 0.0], abs=0.0)
    assert xy[-1] == pytest.approx([0.5, 2.0], abs=1e-6)  # to its right, ahead
    assert travel == pytest.approx(math.hypot(2.0, 0.5), rel=1e-6) and path == pytest.approx(
        59 / 30 + math.hypot(1 / 30, 0.5), rel=1e-5
    )
    shaking = torch.zeros(frames, 322, dtype=torch.float64)
    shaking[:, SLICES["trans"].start] = 0.01 * (1 - 2 * (torch.arange(frames, dtype=torch.float64) % 2))
    _, travel, path = root_path(Motion(shaking.float()))
    assert travel == pytest.approx(0.0, abs=1e-7) and path == pytest.approx(1.2, rel=1e-5)  # 60 steps of 2 cm
    assert np.isfinite(xy).all()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"frames": 0}, "frames must be"), ({"panel": (20, 80)}, "too small"), ({"out": "sheet.jpg"}, ".png")],
)
def test_bad_arguments_are_one_line_errors(tmp_path, make_motion, kwargs, match):
    out = tmp_path / kwargs.pop("out", "sheet.png")
    with pytest.raises(ConfigError, match=match):
        render_contact_sheet([("walk", make_motion(10))], out, **kwargs)
    with pytest.raises(ConfigError, match="at least one"):
        render_contact_sheet([], tmp_path / "empty.png")
    assert not out.exists()
