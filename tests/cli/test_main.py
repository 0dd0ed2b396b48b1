"""The dispatcher and the CLI error policy (exit codes 0/1/2/130, one line, tracebacks only with --debug)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import uuid
from collections.abc import Callable
from pathlib import Path

import pytest

from motioncraft import __version__
from motioncraft.cli.errors import run_guarded
from motioncraft.cli.main import COMMANDS, build_parser, dispatch, main
from motioncraft.errors import ConfigError


def run_cli(*args: str, cwd: Path, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "motioncraft.cli.main", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env={**os.environ, **(env or {})},
        timeout=120,
    )


def test_help_lists_only_registered_commands_and_imports_no_heavy_module(tmp_path: Path) -> None:
    code = textwrap.dedent(
        """
        import contextlib, io, json, sys
        from motioncraft.cli.main import main
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            rc = main(["--help"])
        heavy = sorted({m.split(".")[0] for m in sys.modules} & {"torch", "lightning", "librosa", "rich", "gradio"})
        print(json.dumps({"rc": rc, "help": out.getvalue(), "heavy": heavy}))
        """
    )
    result = json.loads(
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=tmp_path).stdout
    )
    assert result["rc"] == 0 and result["heavy"] == []
    commands = result["help"].split("commands:\n", 1)[1].split("\n\n", 1)[0].splitlines()
    assert [line.split()[0] for line in commands] == list(COMMANDS)
    assert {"plugins", "recipes"} <= set(COMMANDS)


def test_console_script_help_version_and_subcommand_help(tmp_path: Path) -> None:
    script = Path(sys.executable).with_name("motioncraft")
    if not script.exists():
        pytest.skip(f"console script not installed next to {sys.executable}")
    done = subprocess.run([str(script), "--version"], capture_output=True, text=True, cwd=tmp_path)
    assert (done.returncode, done.stdout.strip()) == (0, f"motioncraft {__version__}")
    done = run_cli("plugins", "--help", cwd=tmp_path)
    assert done.returncode == 0 and done.stdout.startswith("usage: motioncraft plugins")


def test_no_command_prints_help_and_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([]) == 2
    assert "commands:" in capsys.readouterr().err


def test_unknown_command_and_unknown_global_flag_are_usage_errors(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["dance"]) == 2
    assert "invalid choice: 'dance'" in capsys.readouterr().err
    assert main(["--colour", "plugins"]) == 2
    assert "unrecognized arguments: --colour" in capsys.readouterr().err


@pytest.fixture
def fake_command(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Callable[..., int]:
    """A subcommand module on sys.path whose behaviour the first argument picks."""
    module = f"mc_fake_cmd_{uuid.uuid4().hex[:8]}"
    (tmp_path / f"{module}.py").write_text(
        textwrap.dedent(
            """
            import json, sys
            from motioncraft.errors import ConfigError, InputFileError

            def main(argv):
                print(json.dumps(argv))
                action = argv[0] if argv else "ok"
                if action == "user":
                    raise InputFileError("not a WAV file", path="talk.wav")
                if action == "multi":
                    raise ConfigError("first line\\nsecond line")
                if action == "bug":
                    raise ZeroDivisionError("division by zero")
                if action == "interrupt":
                    raise KeyboardInterrupt
                if action == "usage":
                    raise SystemExit(2)
                return 0
            """
        )
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    table = {"fake": (module, "a fake command"), **COMMANDS}

    def run(*argv: str, debug: bool | None = None) -> int:
        return run_guarded(lambda a: dispatch(a, table), list(argv), debug=debug)

    return run


def test_dispatch_forwards_the_rest_verbatim(fake_command: Callable[..., int], capsys) -> None:
    assert fake_command("fake", "ok", "--debug", "--", "-x") == 0
    assert json.loads(capsys.readouterr().out) == ["ok", "--debug", "--", "-x"]
    assert "a fake command" in build_parser({"fake": ("x", "a fake command")}).format_help()


@pytest.mark.parametrize(
    ("action", "code", "message"),
    [
        ("user", 2, "motioncraft: error: talk.wav: not a WAV file"),
        ("multi", 2, "motioncraft: error: first line | second line"),
        (
            "bug",
            1,
            "motioncraft: internal error: ZeroDivisionError: division by zero (run with --debug for the traceback)",
        ),
        ("interrupt", 130, "motioncraft: interrupted"),
        ("usage", 2, None),
        ("ok", 0, None),
    ],
)
def test_error_policy(fake_command: Callable[..., int], capsys, action: str, code: int, message: str | None) -> None:
    assert fake_command("fake", action, debug=False) == code
    err = capsys.readouterr().err
    if message is None:
        assert err == ""
    else:
        assert err.splitlines() == [message]


def test_debug_prints_the_traceback_then_the_line(fake_command: Callable[..., int], capsys) -> None:
    assert fake_command("fake", "bug", debug=True) == 1
    err = capsys.readouterr().err
    assert err.startswith("Traceback (most recent call last):") and "ZeroDivisionError" in err
    assert err.splitlines()[-1] == "motioncraft: internal error: ZeroDivisionError: division by zero"
    assert fake_command("fake", "user", debug=True) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and err.splitlines()[-1] == "motioncraft: error: talk.wav: not a WAV file"


def test_run_guarded_for_subcommands_run_directly(monkeypatch: pytest.MonkeyPatch, capsys) -> None:
    def fails(argv: list[str]) -> int:
        raise ConfigError(f"bad {argv[0]}")

    assert run_guarded(fails, ["lr"]) == 2
    assert capsys.readouterr().err == "motioncraft: error: bad lr\n"
    monkeypatch.setenv("MOTIONCRAFT_DEBUG", "1")
    assert run_guarded(fails, ["lr"]) == 2
    assert "Traceback" in capsys.readouterr().err
    assert run_guarded(lambda argv: None, []) == 0
    assert run_guarded(lambda argv: 3, []) == 3


def test_real_subprocess_error_is_one_line_without_traceback(tmp_path: Path) -> None:
    done = run_cli("recipes", "show", "no/such-recipe", cwd=tmp_path)
    assert done.returncode == 2
    assert len(done.stderr.splitlines()) == 1 and done.stderr.startswith("motioncraft: error: unknown recipe")
    assert "Traceback" not in done.stderr
    done = run_cli("--debug", "recipes", "show", "no/such-recipe", cwd=tmp_path)
    assert done.returncode == 2 and "Traceback (most recent call last)" in done.stderr
