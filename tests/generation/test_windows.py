from __future__ import annotations

import pytest

from motioncraft.generation.windows import plan_windows


def _covers(windows, total):
    produced = []
    for w in windows:
        produced.extend(range(w.start + w.known, w.end))
    return produced == list(range(total))


@pytest.mark.parametrize(("total", "window", "overlap"), [(50, 196, 49), (300, 196, 49), (5400, 64, 16), (65, 64, 16)])
def test_windows_produce_every_frame_once_with_bounded_length(total, window, overlap):
    windows = plan_windows([(0, total)], window, overlap)
    assert _covers(windows, total)
    assert all(w.length <= window for w in windows)
    assert windows[0].known == 0 and all(w.known == min(overlap, w.start + w.known) for w in windows[1:])


def test_a_new_prompt_starts_a_new_window_conditioned_on_the_previous_one():
    windows = plan_windows([(0, 120), (120, 300)], 64, 16)
    assert _covers(windows, 300)
    first_of_second = next(w for w in windows if w.segment == 1)
    assert first_of_second.start + first_of_second.known == 120 and first_of_second.known == 16


def test_bad_plans():
    with pytest.raises(ValueError, match="overlap"):
        plan_windows([(0, 10)], 8, 8)
    with pytest.raises(ValueError, match="consecutive"):
        plan_windows([(0, 10), (12, 20)], 8, 2)
