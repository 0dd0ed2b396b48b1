"""The path of a motion, in a window's own frame: what the backbone's canonical windows are anchored on."""

from __future__ import annotations

import math

import numpy as np
import torch

from motioncraft.motion.layout import SLICES
from motioncraft.motion.representation import MotionRepresentation
from motioncraft_trajectory.encoder import TrajectoryEncoder
from motioncraft_trajectory.metrics import RootPathError
from motioncraft_trajectory.path import motion_path, window_frame


def _walk(frames: int = 40, yaw: float = 0.7, start=(2.0, -1.0)) -> torch.Tensor:
    """A body facing ``yaw`` walking forward 1 m/s from ``start``, turning 0.5 rad/s."""
    data = torch.zeros(frames, 322)
    t = torch.arange(frames) / 30.0
    heading = yaw + 0.5 * t
    data[:, SLICES["root_orient"].start + 1] = heading  # a rotation about +Y
    step = torch.stack([torch.sin(heading), torch.cos(heading)], dim=-1) / 30.0
    pos = torch.tensor(start) + torch.cumsum(step, dim=0) - step[0]
    data[:, SLICES["trans"].start] = pos[:, 0]
    data[:, SLICES["trans"].start + 1] = 0.9
    data[:, SLICES["trans"].start + 2] = pos[:, 1]
    return data


def test_the_window_frame_is_the_backbones_canonical_frame():
    motion = _walk()
    local = window_frame(torch.from_numpy(motion_path(motion))[None].double())[0]
    canonical, _ = MotionRepresentation(canonical=True).encode(motion[None].double())
    trans = canonical[0, :, SLICES["trans"]]
    torch.testing.assert_close(local[:, 0], trans[:, 0], atol=1e-5, rtol=0)
    torch.testing.assert_close(local[:, 1], trans[:, 2], atol=1e-5, rtol=0)
    # it starts at the origin facing +Z and walks forward (+Z), turning left (+X)
    torch.testing.assert_close(local[0], torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=local.dtype), atol=1e-6, rtol=0)
    assert local[-1, 1] > 1.0 and local[-1, 0] > 0.1
    np.testing.assert_allclose(math.atan2(local[-1, 2], local[-1, 3]), 0.5 * 39 / 30, atol=1e-5)


def test_the_encoder_sees_only_the_path_relative_to_its_first_frame():
    encoder = TrajectoryEncoder(out_dim=8).eval()
    path = torch.from_numpy(motion_path(_walk()))[None]
    moved = torch.from_numpy(motion_path(_walk(yaw=-2.0, start=(-5.0, 7.0))))[None]
    torch.testing.assert_close(encoder(path), encoder(moved), atol=1e-5, rtol=0)
    other = torch.from_numpy(motion_path(torch.flip(_walk(), [0])))[None]
    assert not torch.allclose(encoder(path), encoder(other), atol=1e-3)


def test_root_path_error_is_zero_on_the_motion_itself_and_metres_off_it():
    motion = _walk()[None]
    batch = {
        "frame_mask": torch.ones(1, 40, dtype=torch.bool),
        "cond": {"trajectory": torch.from_numpy(motion_path(motion[0]))[None]},
        "cond_mask": {"trajectory": torch.ones(1, 40, dtype=torch.bool)},
    }
    metric = RootPathError()
    metric.update(motion, batch)
    assert float(metric.compute()["path_error"]) < 1e-5
    standing = motion.clone()
    standing[:, :, SLICES["trans"]] = motion[:, :1, SLICES["trans"]]
    metric = RootPathError()
    metric.update(standing, batch)
    expected = window_frame(batch["cond"]["trajectory"].double())[0, :, :2].norm(dim=-1).mean()
    np.testing.assert_allclose(float(metric.compute()["path_error"]), float(expected), rtol=1e-4)
