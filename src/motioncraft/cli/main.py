"""``motioncraft`` — the command-line entry point.

Subcommands come from one table, :data:`COMMANDS`, and their modules are imported only when that
subcommand runs, so ``motioncraft --help`` imports neither torch nor Lightning. Adding a subcommand is
one line in the table naming ``module`` (its ``main``) or ``module:function``, a callable
``(argv: list[str]) -> int`` that builds its own parser
(``prog="motioncraft NAME"``) so ``motioncraft NAME --help`` works. A command that uses modality plugins
discovers them once and passes that :class:`~motioncraft.plugins.registry.Registry` down; it takes a keyword
``registry`` so that ``--strict-plugins`` can hand it the registry it already checked.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import sys
from collections.abc import Mapping, Sequence
from types import MappingProxyType

from motioncraft import __version__
from motioncraft.cli.errors import PROG, run_guarded
from motioncraft.cli.parsing import CommandParser

#: subcommand -> (``"module"`` exposing ``main(argv) -> int``, or ``"module:function"``; one-line help)
COMMANDS: Mapping[str, tuple[str, str]] = MappingProxyType(
    {
        "quickstart": (
            "motioncraft.cli.quickstart",
            "build the synthetic dataset, train, and generate examples (CPU minutes)",
        ),
        "fit": ("motioncraft.cli.train:fit", "train a model from a recipe (LightningCLI fit)"),
        "validate": ("motioncraft.cli.train:validate", "evaluate a recipe's model on the validation split"),
        "test": ("motioncraft.cli.train:test", "evaluate a recipe's model on the test split"),
        "generate": (
            "motioncraft.cli.generate",
            "generate motion from text and/or the control signals of installed modalities",
        ),
        "stream": (
            "motioncraft.cli.stream",
            "generate motion continuously from live audio (PCM on stdin or a file in chunks)",
        ),
        "export": ("motioncraft.cli.export", "convert a motion file to mc/AMASS/BEAT2 npz, BVH or glTF (with fingers)"),
        "render": ("motioncraft.cli.render", "render a motion to an MP4 (with sound) or GIF preview"),
        "serve": ("motioncraft.cli.serve", "serve a web page to generate and view motion in 3D in your browser"),
        "push": ("motioncraft.cli.push", "upload a trained model or branch to the Hugging Face Hub with a model card"),
        "data": ("motioncraft.cli.data", "build datasets in the MotionCraft format and summarise them"),
        "plugins": ("motioncraft.cli.plugins", "list the installed modality plugins and check them (doctor)"),
        "recipes": ("motioncraft.cli.recipes", "list, show and copy the shipped recipes"),
        "eval": ("motioncraft.cli.eval", "score a model with the MC-Bench protocol (results.json + results.md)"),
        "ablate": ("motioncraft.cli.ablate", "train and score the paper's ablation rows (static/dynamic graph, sizes)"),
    }
)


def build_parser(commands: Mapping[str, tuple[str, str]] = COMMANDS) -> argparse.ArgumentParser:
    """The top-level parser: global flags and the command name (:func:`dispatch` forwards the rest)."""
    width = max((len(name) for name in commands), default=0)
    listing = "\n".join(f"  {name:<{width}}  {help_}" for name, (_, help_) in commands.items())
    parser = CommandParser(
        prog=PROG,
        usage=f"{PROG} [-h] [--version] [--debug] [--strict-plugins] COMMAND [ARGS ...]",
        description="Whole-body SMPL-X motion from text and control signals (modality plugins).",
        epilog=f"commands:\n{listing}\n\nRun '{PROG} COMMAND --help' for the options of a command.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        allow_abbrev=False,
    )
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    parser.add_argument("--debug", action="store_true", help="print the traceback of any error")
    parser.add_argument(
        "--strict-plugins",
        action="store_true",
        help="fail (exit code 2) when any installed modality plugin is broken, incompatible or duplicated",
    )
    parser.add_argument("command", nargs="?", choices=list(commands), metavar="COMMAND", help=argparse.SUPPRESS)
    return parser


def dispatch(argv: Sequence[str], commands: Mapping[str, tuple[str, str]] = COMMANDS) -> int:
    """Parse the global flags and run the chosen subcommand (without the error policy)."""
    parser = build_parser(commands)
    head, rest = _split(argv)
    args = parser.parse_args(head)
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    ref, _ = commands[args.command]
    module_name, _, function = ref.partition(":")
    command = getattr(importlib.import_module(module_name), function or "main")
    if args.strict_plugins:
        from motioncraft.plugins.registry import Registry

        registry = Registry.discover(strict=True)
        if "registry" in inspect.signature(command).parameters:  # the command uses this registry, not a rescan
            return command(rest, registry=registry)
    return command(rest)


def main(argv: Sequence[str] | None = None) -> int:
    """Console-script entry point; returns the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    head, _ = _split(argv)
    return run_guarded(dispatch, argv, debug=True if "--debug" in head else None)


def _split(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """``(global flags + command name, the command's own arguments)``: the rest is forwarded verbatim."""
    argv = list(argv)
    for i, token in enumerate(argv):
        if not token.startswith("-"):
            return argv[: i + 1], argv[i + 1 :]
    return argv, []


if __name__ == "__main__":
    sys.exit(main())
