"""``motioncraft quickstart``'s text example: a prompt timeline, checked before anything is trained."""

from __future__ import annotations

import pytest

from motioncraft.cli.generate import build_parser as generate_parser
from motioncraft.cli.quickstart import TEXT_SECONDS, TEXT_TIMELINE, _text_example
from motioncraft.errors import ConfigError
from motioncraft.generation.timeline import build_timeline


def test_default_text_example_is_the_walk_then_wave_timeline():
    argv = _text_example(None, None)
    assert argv == [
        "--text",
        TEXT_TIMELINE[0][0],
        "--text",
        TEXT_TIMELINE[1][0],
        "--at",
        ",".join(f"{at:g}" for _, at in TEXT_TIMELINE),
    ]
    args = generate_parser().parse_args(["--model", "m", "--out", "o", *argv])  # what the quick start hands on
    assert args.text == [t for t, _ in TEXT_TIMELINE] and args.at == "0,3.5"
    segments = build_timeline(args.text, [0.0, 3.5], TEXT_SECONDS)
    assert [s.text for s in segments] == ["a person walks forward", "a person waves with the right hand"]


@pytest.mark.parametrize(
    ("texts", "at", "expected"),
    [
        (["a person jumps"], None, ["--text", "a person jumps"]),
        (["a person walks", "a person sits"], None, ["--text", "a person walks", "--text", "a person sits"]),
        (
            ["a person walks", "a person sits"],
            "0,2",
            ["--text", "a person walks", "--text", "a person sits", "--at", "0,2"],
        ),
    ],
)
def test_own_captions_pass_through(texts, at, expected):
    assert _text_example(texts, at) == expected


@pytest.mark.parametrize(
    ("texts", "at", "message"),
    [
        (None, "0", "--at needs one --text"),
        (["a person walks"], "0,2", "2 start time(s) for 1 prompt"),
        (["a person walks", "a person sits"], "1,2", "must begin at 0"),
        (["a person walks", "a person sits"], "0,6", "at or after the end"),
        (["a person walks", "  "], None, "prompt 2 is empty"),
        (["a person walks", "a person sits"], "0,x", "comma-separated seconds"),
    ],
)
def test_bad_timeline_is_a_config_error(texts, at, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        _text_example(texts, at)
