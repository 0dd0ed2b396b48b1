from __future__ import annotations

import pytest

from motioncraft.errors import ConfigError, InputFileError
from motioncraft.generation.timeline import build_timeline, parse_at, read_timeline


def test_prompts_with_start_times_cover_the_motion():
    segments = build_timeline(["a person walks forward", "then sits down"], [0.0, 4.0], 7.0)
    assert [(s.text, s.start, s.end) for s in segments] == [
        ("a person walks forward", 0.0, 4.0),
        ("then sits down", 4.0, 7.0),
    ]
    assert segments[1].frames(30) == (120, 210)


def test_prompts_without_times_split_the_duration_evenly():
    segments = build_timeline(["a", "b", "c"], None, 9.0)
    assert [s.start for s in segments] == [0.0, 3.0, 6.0]


@pytest.mark.parametrize(
    ("starts", "message"),
    [([0.0], "start time"), ([1.0, 2.0], "begin at 0"), ([0.0, 0.0], "increase"), ([0.0, 9.0], "after the end")],
)
def test_bad_start_times(starts, message):
    with pytest.raises(ConfigError, match=message):
        build_timeline(["a", "b"] if len(starts) == 2 else ["a", "b"], starts, 8.0)


def test_empty_prompt_is_an_error():
    with pytest.raises(ConfigError, match="empty"):
        build_timeline(["walk", "  "], [0, 2], 4)


def test_parse_at():
    assert parse_at("0,4,7.5") == [0.0, 4.0, 7.5]
    with pytest.raises(ConfigError, match="--at"):
        parse_at("0,four")


def test_timeline_files(tmp_path):
    txt = tmp_path / "plan.txt"
    txt.write_text("# my plan\n0 a person walks forward\n4\tthen sits down\n")
    assert read_timeline(txt) == (["a person walks forward", "then sits down"], [0.0, 4.0])
    yml = tmp_path / "plan.yaml"
    yml.write_text("- {at: 0, text: wave}\n- {at: 2.5, text: bow}\n")
    assert read_timeline(yml) == (["wave", "bow"], [0.0, 2.5])
    bad = tmp_path / "bad.txt"
    bad.write_text("soon a person jumps\n")
    with pytest.raises(InputFileError, match="line 1"):
        read_timeline(bad)
    with pytest.raises(InputFileError, match="not found"):
        read_timeline(tmp_path / "missing.yaml")
