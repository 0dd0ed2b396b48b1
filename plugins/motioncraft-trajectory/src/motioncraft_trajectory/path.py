"""The path signal: ``(x, z, sin yaw, cos yaw)`` per frame, and re-expressing it in a window's own frame.

``yaw`` is the heading about +Y (0 facing +Z), as :func:`motioncraft.motion.representation.heading` measures
it from the root orientation; ``x``/``z`` are the root translation's ground-plane coordinates. Those are
exactly what the backbone's canonical windows are anchored on (their first frame's translation and heading),
so :func:`window_frame` gives the path in the frame the backbone generates in.
"""

from __future__ import annotations

import numpy as np
import torch

from motioncraft.motion.layout import SLICES
from motioncraft.motion.representation import heading, rotate_vectors_about_up


def motion_path(motion: np.ndarray | torch.Tensor) -> np.ndarray:
    """``(F, 4)`` float32 path features of a raw ``(F, 322)`` motion: its root's x, z, sin yaw, cos yaw."""
    data = torch.as_tensor(np.asarray(motion, dtype=np.float64))
    yaw = heading(data[:, SLICES["root_orient"]])
    trans = data[:, SLICES["trans"]]
    out = torch.stack([trans[:, 0], trans[:, 2], torch.sin(yaw), torch.cos(yaw)], dim=-1)
    return out.numpy().astype(np.float32)


def window_frame(features: torch.Tensor) -> torch.Tensor:
    """Paths ``(B, T, 4)`` re-expressed in each row's first frame: that frame at the origin, facing +Z.

    Positions are turned by minus the first frame's yaw about the vertical axis, headings become
    ``(sin, cos)`` of the yaw relative to it.
    """
    xz, sc = features[..., :2], features[..., 2:]
    yaw = torch.atan2(sc[..., 0], sc[..., 1])
    yaw0 = yaw[:, :1]
    points = torch.stack([xz[..., 0], torch.zeros_like(xz[..., 0]), xz[..., 1]], dim=-1)
    points = rotate_vectors_about_up(points - points[:, :1], -yaw0)
    rel = yaw - yaw0
    return torch.stack([points[..., 0], points[..., 2], torch.sin(rel), torch.cos(rel)], dim=-1)
