"""The numpy z-buffer rasteriser and the mannequin's pose mapping."""

from __future__ import annotations

import numpy as np

from motioncraft.render import build_scene
from motioncraft.render.mannequin_video import MannequinRenderer, rasterize
from motioncraft.skeleton import JOINT_INDEX


def _coverage(triangles, depths, shape, **kwargs) -> np.ndarray:
    pix, face = rasterize(np.asarray(triangles, float), np.asarray(depths, float), shape, **kwargs)
    out = np.full(shape[0] * shape[1], -1)
    out[pix] = face
    return out.reshape(shape)


def test_pixels_whose_centres_are_inside_are_covered():
    # right triangle with legs along the top and left edges: covers centres with x + y < 6
    cover = _coverage([[[0, 0], [6, 0], [0, 6]]], [[1, 1, 1]], (8, 8))
    rows, cols = np.mgrid[0:8, 0:8]
    np.testing.assert_array_equal(cover == 0, (cols + 0.5) + (rows + 0.5) <= 6)


def test_winding_does_not_matter_and_degenerate_triangles_are_skipped():
    ccw = _coverage([[[1, 1], [5, 1], [1, 5]]], [[1, 1, 1]], (6, 6))
    cw = _coverage([[[1, 1], [1, 5], [5, 1]]], [[1, 1, 1]], (6, 6))
    np.testing.assert_array_equal(ccw, cw)
    assert (_coverage([[[1, 1], [3, 3], [5, 5]]], [[1, 1, 1]], (6, 6)) == -1).all()


def test_nearest_triangle_wins_with_interpolated_depth():
    square = [[0, 0], [8, 0], [8, 8]], [[0, 0], [8, 8], [0, 8]]
    near_left = [[[0, 0], [8, 0], [0, 8]]]
    tris = [*square, *near_left]
    # the big square at depth 5; the third triangle's depth goes from 0 (left) to 10 (right)
    depths = [[5, 5, 5], [5, 5, 5], [0, 10, 0]]
    cover = _coverage(tris, depths, (8, 8))
    assert cover[0, 0] == 2  # depth ~0.6 < 5
    assert cover[0, 6] in (0, 1)  # depth ~8 > 5: the square is in front
    assert (cover >= 0).all()


def test_big_triangles_use_larger_grids_and_are_clipped():
    cover = _coverage([[[-50, -50], [400, -50], [-50, 400]]], [[1, 1, 1]], (100, 120))
    assert (cover == 0).all()


def test_depth_limit_hides_what_is_behind_the_floor():
    limit = np.full((4, 4), 3.0)
    limit[:, :2] = 0.5
    cover = _coverage(
        [[[0, 0], [4, 0], [4, 4]], [[0, 0], [4, 4], [0, 4]]], [[1, 1, 1], [1, 1, 1]], (4, 4), depth_limit=limit
    )
    assert (cover[:, :2] == -1).all() and (cover[:, 2:] >= 0).all()


def test_mannequin_skeleton_matches_our_forward_kinematics(make_motion):
    """Root rotation, translation, body and finger poses reach mannequin-x the way SMPL-X defines them."""
    motion = make_motion(frames=3)
    scene = build_scene(motion, views=("front",), size=(64, 48))
    renderer = MannequinRenderer(scene)
    transforms = renderer.model.joint_transforms(renderer.pose(0, 3))
    matched = 0
    for i, name in enumerate(renderer.model.joint_names):  # "L_Knee" -> "left_knee", "Spine1" -> "spine1"
        side, _, rest = name.partition("_")
        ours = {"L": "left_", "R": "right_"}[side] + rest.lower() if rest else name.lower()
        if ours in JOINT_INDEX:
            np.testing.assert_allclose(transforms[:, i, :3, 3], scene.joints[:, JOINT_INDEX[ours]], atol=1e-5)
            matched += 1
    assert matched == 52  # all SMPL-X joints but jaw and eyes
