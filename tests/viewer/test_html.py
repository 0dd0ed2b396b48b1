"""The in-browser 3D view's HTML from arrays: the joints it carries, its script, escaping and bad arrays."""

from __future__ import annotations

import base64
import html
import json
import re

import numpy as np
import pytest

from motioncraft.viewer import viewer_html, viewer_payload, viewer_script

PARENTS = (-1, 0, 1)


def _joints(frames: int = 4) -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.normal(size=(frames, len(PARENTS), 3))


def _payload_of(text: str) -> dict:
    match = re.search(r'data-motion="([^"]*)"', text)
    return json.loads(html.unescape(match.group(1)))


def test_payload_carries_the_joints_and_the_floor():
    joints = _joints()
    payload = viewer_payload(joints, PARENTS, 25.0, sides=(0, 1, -1))
    positions = np.frombuffer(base64.b64decode(payload["positions"]), dtype="<f4").reshape(joints.shape)
    np.testing.assert_allclose(positions, joints, rtol=1e-6, atol=1e-6)
    assert payload["parents"] == [-1, 0, 1] and payload["sides"] == [0, 1, -1]
    assert payload["frames"] == 4 and payload["fps"] == 25.0
    assert payload["floor_y"] == pytest.approx(joints[..., 1].min())  # no floor given: the lowest joint
    assert viewer_payload(joints, PARENTS, 25.0, floor_y=-2.0)["floor_y"] == -2.0
    assert viewer_payload(joints, PARENTS, 25.0)["sides"] == [0, 0, 0]
    # playback's first frame (a live view starts at its newest chunk), clamped to the frames there are
    assert viewer_payload(joints, PARENTS, 25.0)["start"] == 0
    assert viewer_payload(joints, PARENTS, 25.0, start=2)["start"] == 2
    assert viewer_payload(joints, PARENTS, 25.0, start=9)["start"] == 3


def test_html_is_self_contained_and_escapes_its_data():
    text = viewer_html(_joints(), PARENTS, 30.0, title="</script><b>x</b>")
    assert (
        'class="mc-viewer"' in text and "<canvas" in text and 'class="mc-play"' in text and 'class="mc-scrub"' in text
    )
    assert text.endswith(f"<script>{viewer_script()}</script>") and "MotionCraftViewer" in viewer_script()
    assert "&lt;/script&gt;&lt;b&gt;" in text  # the title is text, not markup
    assert not re.search(r"https?://", text), "the viewer must not load anything from the network"
    assert _payload_of(text)["frames"] == 4
    assert "<script>" not in viewer_html(_joints(), PARENTS, 30.0, include_script=False)


@pytest.mark.parametrize(
    ("joints", "sides", "match"),
    [
        (np.zeros((4, 2, 3)), None, r"\(F, 3, 3\)"),
        (np.zeros((0, 3, 3)), None, "F >= 1"),
        (np.zeros((4, 3, 3)), (0,), "sides"),
    ],
)
def test_refuses_arrays_that_do_not_fit(joints, sides, match):
    with pytest.raises(ValueError, match=match):
        viewer_payload(joints, PARENTS, 30.0, sides=sides)
