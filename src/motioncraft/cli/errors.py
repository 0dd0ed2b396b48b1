"""The CLI's error policy, shared by the dispatcher and by subcommands run directly.

- a :class:`~motioncraft.errors.MotionCraftError` (the user can fix it): one line
  ``motioncraft: error: <message>`` on stderr, exit code 2;
- argparse usage errors: argparse's own message, exit code 2;
- any other exception (a bug): ``motioncraft: internal error: <Type>: <message> (run with --debug for the
  traceback)``, exit code 1;
- Ctrl-C: one line, exit code 130.

With ``debug`` the traceback is printed before the one-line message.
"""

from __future__ import annotations

import contextlib
import os
import sys
import traceback
from collections.abc import Callable, Sequence

from motioncraft.errors import MotionCraftError

PROG = "motioncraft"
#: set to 1 to get tracebacks from subcommands run as ``python -m motioncraft.cli.<name>``
DEBUG_ENV = "MOTIONCRAFT_DEBUG"
EXIT_INTERNAL = 1
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141

CommandMain = Callable[[list[str]], int | None]


def one_line(text: str) -> str:
    """``text`` with its lines joined by ``" | "`` so an error never spans several lines."""
    return " | ".join(line.strip() for line in str(text).splitlines() if line.strip())


def format_user_error(exc: MotionCraftError) -> str:
    return f"{PROG}: error: {one_line(str(exc))}"


def format_internal_error(exc: BaseException, *, debug: bool = False) -> str:
    message = one_line(str(exc))
    head = f"{PROG}: internal error: {type(exc).__name__}" + (f": {message}" if message else "")
    return head if debug else f"{head} (run with --debug for the traceback)"


def debug_from_env() -> bool:
    return os.environ.get(DEBUG_ENV, "").strip().lower() in {"1", "true", "yes", "on"}


def run_guarded(fn: CommandMain, argv: Sequence[str], *, debug: bool | None = None) -> int:
    """Run ``fn(argv)`` under the CLI error policy and return the process exit code.

    ``debug=None`` reads ``MOTIONCRAFT_DEBUG`` from the environment. ``SystemExit`` (argparse's
    ``--help`` and usage errors) is turned into its exit code rather than propagated.
    """
    debug = debug_from_env() if debug is None else debug
    try:
        code = fn(list(argv))
        sys.stdout.flush()
        return 0 if code is None else int(code)
    except SystemExit as exc:
        return _system_exit_code(exc)
    except KeyboardInterrupt:
        if debug:
            traceback.print_exc()
        print(f"{PROG}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # stdout was closed early (e.g. piped into `head`): silence the flush at interpreter exit
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except MotionCraftError as exc:
        if debug:
            traceback.print_exc()
        print(format_user_error(exc), file=sys.stderr)
        return int(getattr(exc, "exit_code", 2))
    except Exception as exc:  # the last line of defence: any bug becomes one line and exit code 1
        if debug:
            traceback.print_exc()
        print(format_internal_error(exc, debug=debug), file=sys.stderr)
        return EXIT_INTERNAL


def _system_exit_code(exc: SystemExit) -> int:
    if exc.code is None:
        return 0
    if isinstance(exc.code, int):
        return exc.code
    print(exc.code, file=sys.stderr)
    return EXIT_INTERNAL


def _silence_stdout() -> None:
    with contextlib.suppress(OSError, ValueError):  # ValueError: stdout without a descriptor (captured)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
