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
    assert windows[0].known == 0 and all(w.known >= min(overlap, w.start + w.known) for w in windows[1:])
    assert all(w.length - w.known <= window - overlap for w in windows[1:])


@pytest.mark.parametrize(("total", "window", "overlap"), [(65, 64, 16), (300, 196, 49), (5400, 64, 16), (130, 64, 0)])
def test_every_window_after_the_first_is_full_length(total, window, overlap):
    # 7fcffa7 planned a last window of 17 frames, 16 of them known, for 65 frames in windows of 64
    windows = plan_windows([(0, total)], window, overlap)
    assert len(windows) > 1 and all(w.length == window for w in windows)
    last = windows[-1]
    assert last.end == total and last.known == window - (total - windows[-2].end)


def test_full_length_windows_reach_back_across_a_prompt_change():
    windows = plan_windows([(0, 100), (100, 110), (110, 200)], 64, 16)
    assert _covers(windows, 200)
    assert all(w.length == 64 for w in windows[1:])
    short = next(w for w in windows if w.segment == 1)
    assert (short.start, short.end, short.known) == (46, 110, 54)  # 10 new frames after 54 of the first prompt


def test_a_short_motion_keeps_its_windows_as_long_as_the_motion():
    windows = plan_windows([(0, 3), (3, 40)], 64, 16)
    assert [(w.start, w.end, w.known, w.segment) for w in windows] == [(0, 3, 0, 0), (0, 40, 3, 1)]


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
