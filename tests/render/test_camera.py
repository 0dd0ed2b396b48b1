"""Preview cameras: named views relative to the subject's heading, framing, floor ray casting."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from motioncraft.errors import ConfigError
from motioncraft.geometry.rotations import axis_angle_to_matrix
from motioncraft.render.camera import heading, plan_cameras


def _plan(joints, views, facing=(0.0, 0.0, 1.0), size=(200, 300), floor_y=0.0):
    return plan_cameras(joints, views, [size] * len(views), facing=np.asarray(facing), floor_y=floor_y, fps=30.0)


def _stick(frames: int = 3) -> np.ndarray:
    """Pelvis at the origin height 1, head above, left hand at +X (the subject's left), nose at +Z."""
    joints = np.zeros((frames, 55, 3))
    joints[:, :, 1] = 1.0
    joints[:, 15] = [0.0, 1.6, 0.0]  # head
    joints[:, 20] = [0.5, 1.3, 0.0]  # left wrist
    joints[:, 22] = [0.0, 1.6, 0.2]  # jaw, in front
    joints[:, 10] = [0.0, 0.05, 0.1]  # left toe
    return joints


def test_front_view_shows_the_subjects_left_on_screen_right():
    (front,) = _plan(_stick(), ["front"])
    px, depth = front.project(_stick()[0], 0)
    assert px[20, 0] > px[0, 0]  # left wrist right of the pelvis
    assert px[15, 1] < px[0, 1]  # head above the pelvis (pixel y grows downwards)
    assert depth[22] < depth[15]  # the jaw (front of the face) is nearer the camera


def test_side_view_puts_forward_on_screen_right_and_back_view_mirrors_front():
    side, back = _plan(_stick(), ["side", "back"])
    px, _ = side.project(_stick()[0], 0)
    assert px[22, 0] > px[15, 0]
    bx, _ = back.project(_stick()[0], 0)
    assert bx[20, 0] < bx[0, 0]


def test_views_follow_the_initial_heading():
    turn = axis_angle_to_matrix(torch.tensor([0.0, math.pi / 2, 0.0], dtype=torch.float64)).numpy()
    facing = heading(turn)
    np.testing.assert_allclose(facing, [1.0, 0.0, 0.0], atol=1e-12)
    joints = _stick() @ turn.T  # the same body turned to face +X
    (front,) = _plan(joints, ["front"], facing=facing)
    px, depth = front.project(joints[0], 0)
    assert px[20, 0] > px[0, 0]
    assert depth[22] < depth[15]
    # a body lying face down has no horizontal heading: fall back to +Z
    lying = axis_angle_to_matrix(torch.tensor([math.pi / 2, 0.0, 0.0], dtype=torch.float64)).numpy()
    np.testing.assert_allclose(heading(lying), [0.0, 0.0, 1.0])


def test_every_frame_fits_the_panel_with_one_scale():
    rng = np.random.default_rng(0)
    joints = rng.normal(scale=0.4, size=(40, 55, 3)) + [0.0, 1.0, 0.0]
    joints += np.linspace(0, 5, 40)[:, None, None] * [1.0, 0.0, 0.0]  # walks 5 m along x
    for cam in _plan(joints, ["front", "side"], size=(160, 90)):
        for frame in range(len(joints)):
            px, _ = cam.project(joints[frame], frame)
            assert (px >= 0).all() and (px[:, 0] <= cam.width).all() and (px[:, 1] <= cam.height).all()


def test_floor_hits_project_back_onto_their_pixels():
    (cam,) = _plan(_stick(), ["front"], size=(40, 30), floor_y=0.02)
    xz, depth = cam.floor_hits(1, 0.02)
    world = np.stack([xz[..., 0], np.full(depth.shape, 0.02), xz[..., 1]], -1)
    px, back_depth = cam.project(world, 1)
    rows, cols = np.mgrid[0:30, 0:40]
    np.testing.assert_allclose(px[..., 0], cols + 0.5, atol=1e-9)
    np.testing.assert_allclose(px[..., 1], rows + 0.5, atol=1e-9)
    np.testing.assert_allclose(back_depth, depth, atol=1e-9)
    assert depth[0, 0] > depth[-1, 0]  # the floor recedes towards the top of the panel


def test_unknown_views_are_config_errors():
    with pytest.raises(ConfigError, match="front"):
        _plan(_stick(), ["top"])
    with pytest.raises(ConfigError):
        _plan(_stick(), [])
