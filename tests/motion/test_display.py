"""A motion in the 3D view: its posed joints, floor and sides, and notebooks' rich display of a Motion."""

from __future__ import annotations

import base64
import html
import json
import re

import numpy as np
import torch

from motioncraft.motion import layout
from motioncraft.motion.display import motion_viewer_html
from motioncraft.motion.motion import Motion
from motioncraft.skeleton import PARENTS, joint_positions, sole_floor_height


def _motion(frames: int = 10) -> Motion:
    g = torch.Generator().manual_seed(0)
    data = torch.zeros(frames, layout.FRAME_DIM)
    data[:, :156] = 0.3 * torch.randn(frames, 156, generator=g)
    data[:, layout.SLICES["trans"]] = torch.linspace(0, 1, frames)[:, None] * torch.tensor([1.0, 0.0, 0.5])
    return Motion(data, 30.0)


def _payload_of(text: str) -> dict:
    match = re.search(r'data-motion="([^"]*)"', text)
    return json.loads(html.unescape(match.group(1)))


def test_viewer_carries_the_posed_joints_on_the_sole_floor():
    motion = _motion()
    payload = _payload_of(motion_viewer_html(motion, include_script=False))
    positions = np.frombuffer(base64.b64decode(payload["positions"]), dtype="<f4").reshape(10, 55, 3)
    # float32 storage of float64 forward kinematics: half an ULP at ~1 m, 1e-6 m is ample
    np.testing.assert_allclose(positions, joint_positions(motion.data.double()).numpy(), rtol=0, atol=1e-6)
    assert payload["parents"] == list(PARENTS) and payload["frames"] == 10 and payload["fps"] == 30.0
    assert payload["sides"][1] == 1 and payload["sides"][2] == -1 and payload["sides"][0] == 0  # hips, pelvis
    assert payload["floor_y"] == sole_floor_height(motion.data.double())


def test_motion_shows_itself_in_notebooks():
    rich = _motion()._repr_html_()
    assert 'class="mc-viewer"' in rich and "MotionCraftViewer" in rich and "10 frames, 0.33 s" in rich
