"""One CLI grammar: plain-text help everywhere, kebab-case flags with their snake_case spelling accepted,
``ls`` and ``list`` for every listing."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from motioncraft.cli import parsing
from motioncraft.cli.main import COMMANDS, main
from motioncraft.cli.parsing import CommandParser, plain_text
from motioncraft.errors import InputFileError

_MARKUP = re.compile(r"``|:[a-z]+:`")


def test_plain_text_removes_restructured_text_markup() -> None:
    assert plain_text("``motioncraft recipes ls`` lists") == "motioncraft recipes ls lists"
    assert plain_text("see :func:`~motioncraft.audio.load_audio` and :mod:`motioncraft.export`") == (
        "see load_audio and motioncraft.export"
    )
    assert plain_text(":class:`ConfigError`\\ s") == "ConfigErrors"
    assert plain_text("it's 'quoted' and `single`") == "it's 'quoted' and `single`"  # not reST markup to us


@pytest.fixture
def parsers(monkeypatch: pytest.MonkeyPatch) -> list[CommandParser]:
    """Every CommandParser built while the test runs (subcommand parsers included)."""
    made: list[CommandParser] = []
    init = CommandParser.__init__

    def record(self, *args, **kwargs):
        init(self, *args, **kwargs)
        made.append(self)

    monkeypatch.setattr(CommandParser, "__init__", record)
    return made


def _builders() -> list[str]:
    from motioncraft.data.builders import BUILDERS

    return sorted(BUILDERS)


HELP_COMMANDS = [[], *([name] for name in COMMANDS), *(["data", "build", name] for name in _builders())]


@pytest.mark.parametrize("command", HELP_COMMANDS, ids=lambda c: " ".join(c) or "motioncraft")
def test_every_help_is_plain_text_with_kebab_case_flags(command, parsers, capsys) -> None:
    assert main([*command, "--help"]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("usage: motioncraft") and not _MARKUP.search(printed), printed
    assert parsers, "the command's parser is not a CommandParser"
    for parser in parsers:  # the command's own parser and all its subcommands' (recipes list, data info, ...)
        text = parser.format_help()
        assert not _MARKUP.search(text), f"{parser.prog}:\n{text}"
        flags = [s for action in parser._actions for s in action.option_strings if s.startswith("--")]
        assert not [f for f in flags if "_" in f], f"{parser.prog} has snake_case flags: {flags}"


def test_snake_case_spellings_of_kebab_case_flags_are_accepted() -> None:
    p = CommandParser(prog="x")
    p.add_argument("--ckpt-path")
    p.add_argument("--no-progress", action="store_true")
    args, rest = p.parse_known_args(["--ckpt_path", "a.ckpt", "--no_progress", "--trainer.max_steps=5"])
    assert args.ckpt_path == "a.ckpt" and args.no_progress and rest == ["--trainer.max_steps=5"]
    assert p.parse_args(["--ckpt_path=b.ckpt"]).ckpt_path == "b.ckpt"
    assert p.parse_args(["--ckpt-path=c.ckpt"]).ckpt_path == "c.ckpt"
    args, rest = p.parse_known_args(["--", "--ckpt_path"])  # after "--" nothing is a flag
    assert args.ckpt_path is None and rest[-1] == "--ckpt_path"
    assert "ckpt_path" not in p.format_help()  # shown once, kebab-case


def test_subcommands_accept_them_too() -> None:
    from motioncraft.cli.generate import build_parser

    args = build_parser().parse_args(
        [
            "--model",
            "m",
            "--text",
            "hi",
            "--out",
            "o",
            "--npz_convention",
            "mc",
            "--no_progress",
            "--guidance_form",
            "independent",
        ]
    )
    assert args.npz_convention == "mc" and args.no_progress and args.guidance_form == "independent"
    data = parsing.ConfigErrorParser(prog="d")
    sub = data.add_subparsers()
    build = sub.add_parser("build")
    build.add_argument("--num-sequences", type=int)
    assert data.parse_args(["build", "--num_sequences", "3"]).num_sequences == 3


@pytest.mark.parametrize("spelling", ["--ckpt-path", "--ckpt_path"])
def test_fit_reads_the_checkpoint_named_either_way(spelling, tmp_path: Path) -> None:
    from motioncraft.cli.train import run

    missing = tmp_path / "nope.ckpt"
    with pytest.raises(InputFileError, match="nope.ckpt"):
        run("fit", ["--recipe", "t2m/tiny-synth", spelling, str(missing)])


@pytest.mark.parametrize("command", [["recipes"], ["plugins"], ["data"], ["ablate"]])
def test_ls_and_list_are_the_same_listing(command, capsys) -> None:
    outputs = []
    for word in ("list", "ls"):
        assert main([*command, word]) == 0
        outputs.append(capsys.readouterr().out)
    assert outputs[0] == outputs[1] and outputs[0].strip()
    if command == ["ablate"]:
        assert main(["ablate", "--list"]) == 0
        assert capsys.readouterr().out == outputs[0]
