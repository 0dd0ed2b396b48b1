"""show_motion: the 3D view in the running notebook, and a clear error without IPython."""

from __future__ import annotations

import sys
import types

import pytest
import torch

import motioncraft
from motioncraft.errors import MotionCraftError
from motioncraft.motion import layout
from motioncraft.motion.motion import Motion


def test_show_motion_displays_the_viewer(monkeypatch):
    motion = Motion(torch.zeros(5, layout.FRAME_DIM), 30.0)
    shown = []
    display = types.ModuleType("IPython.display")
    display.HTML = lambda text: ("HTML", text)
    display.display = shown.append
    monkeypatch.setitem(sys.modules, "IPython", types.ModuleType("IPython"))
    monkeypatch.setitem(sys.modules, "IPython.display", display)
    motioncraft.show_motion(motion)
    assert shown and shown[0][0] == "HTML" and 'class="mc-viewer"' in shown[0][1]
    monkeypatch.setitem(sys.modules, "IPython.display", None)
    with pytest.raises(MotionCraftError, match="needs IPython"):
        motioncraft.show_motion(motion)
