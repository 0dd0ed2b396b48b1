"""The in-browser 3D view's HTML: the joints it carries, its script, and notebooks' rich display of a Motion."""

from __future__ import annotations

import base64
import html
import json
import re
import sys
import types

import numpy as np
import pytest
import torch

from motioncraft.errors import MotionCraftError
from motioncraft.motion import layout
from motioncraft.motion.motion import Motion
from motioncraft.render.web_viewer import viewer_html, viewer_payload, viewer_script
from motioncraft.skeleton import PARENTS, joint_positions


def _motion(frames: int = 10) -> Motion:
    g = torch.Generator().manual_seed(0)
    data = torch.zeros(frames, layout.FRAME_DIM)
    data[:, :156] = 0.3 * torch.randn(frames, 156, generator=g)
    data[:, layout.SLICES["trans"]] = torch.linspace(0, 1, frames)[:, None] * torch.tensor([1.0, 0.0, 0.5])
    return Motion(data, 30.0)


def _payload_of(text: str) -> dict:
    match = re.search(r'data-motion="([^"]*)"', text)
    return json.loads(html.unescape(match.group(1)))


def test_payload_carries_the_posed_joints():
    motion = _motion()
    payload = viewer_payload(motion)
    positions = np.frombuffer(base64.b64decode(payload["positions"]), dtype="<f4").reshape(10, 55, 3)
    # float32 storage of float64 forward kinematics: half an ULP at ~1 m, 1e-6 m is ample
    np.testing.assert_allclose(positions, joint_positions(motion.data.double()).numpy(), rtol=0, atol=1e-6)
    assert payload["parents"] == list(PARENTS) and payload["frames"] == 10 and payload["fps"] == 30.0
    assert payload["sides"][1] == 1 and payload["sides"][2] == -1 and payload["sides"][0] == 0  # hips, pelvis


def test_html_is_self_contained_and_escapes_its_data():
    motion = _motion()
    text = viewer_html(motion, title="</script><b>x</b>")
    assert 'class="mc-viewer"' in text and "<canvas" in text and 'class="mc-play"' in text and 'class="mc-scrub"' in text
    assert text.endswith(f"<script>{viewer_script()}</script>")
    assert "&lt;/script&gt;&lt;b&gt;" in text  # the title is text, not markup
    assert not re.search(r"https?://", text), "the viewer must not load anything from the network"
    assert _payload_of(text)["frames"] == 10
    assert "<script>" not in viewer_html(motion, include_script=False)


def test_motion_shows_itself_in_notebooks(monkeypatch):
    motion = _motion()
    rich = motion._repr_html_()
    assert 'class="mc-viewer"' in rich and "MotionCraftViewer" in rich and "10 frames, 0.33 s" in rich
    shown = []
    display = types.ModuleType("IPython.display")
    display.HTML = lambda text: ("HTML", text)
    display.display = shown.append
    monkeypatch.setitem(sys.modules, "IPython", types.ModuleType("IPython"))
    monkeypatch.setitem(sys.modules, "IPython.display", display)
    motion.show()
    assert shown and shown[0][0] == "HTML" and 'class="mc-viewer"' in shown[0][1]
    monkeypatch.setitem(sys.modules, "IPython.display", None)
    with pytest.raises(MotionCraftError, match="needs IPython"):
        motion.show()
