"""``motioncraft data``: build datasets from the user's source copies and describe built ones.

    motioncraft data build DATASET [--src PATH ...] --out DIR [--seed N] [--overwrite] [--no-progress] [builder options]
    motioncraft data info DIR [--json]
    motioncraft data list

Builder options are generated from the builder function's keyword parameters (``num_sequences`` →
``--num-sequences``); ``motioncraft data build DATASET --help`` lists them.
"""

from __future__ import annotations

import argparse
import inspect
import json
import sys
import types
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any

from motioncraft.cli.parsing import ConfigErrorParser as _Parser
from motioncraft.errors import ConfigError, InputFileError

PROG = "motioncraft data"
#: Builder parameters the command fills itself (not exposed as builder options).
_COMMON = frozenset({"out_dir", "overwrite", "progress", "seed", "src", "sources"})
_SCALARS: dict[type, Callable[[str], Any]] = {int: int, float: float, str: str, Path: Path}


def main(argv: list[str] | None = None) -> int:
    """Run ``motioncraft data`` with ``argv`` (the arguments after ``data``); returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = _make_parser(argv)
    args = parser.parse_args(argv)
    if not hasattr(args, "run"):
        parser.print_help()
        return 2
    return int(args.run(args))


def _make_parser(argv: list[str]) -> _Parser:
    parser = _Parser(prog=PROG, description="Build MotionCraft datasets and inspect built ones.")
    sub = parser.add_subparsers(title="commands", metavar="{build,info,list}")

    build = sub.add_parser("build", help="build a dataset from a source copy", description="Build a dataset folder.")
    build.add_argument("dataset", help="builder name (see 'motioncraft data list')")
    build.add_argument("--src", type=Path, action="append", help="the source dataset copy (repeatable for mix)")
    build.add_argument("--out", type=Path, required=True, help="dataset folder to create")
    build.add_argument("--seed", type=int, default=None, help="random seed (builders that use one)")
    build.add_argument("--overwrite", action="store_true", help="replace an existing dataset at --out")
    build.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")
    build.set_defaults(run=_run_build, builder=None, builder_options=[])
    name = _dataset_name(argv)
    if name is not None:
        from motioncraft.data.builders import load_builder

        fn = load_builder(name)
        group = build.add_argument_group(f"options of the {name!r} builder")
        options = _add_builder_options(group, fn)
        build.set_defaults(builder=fn, builder_options=options)

    info = sub.add_parser("info", help="describe a built dataset", description="Describe a built dataset.")
    info.add_argument("dir", type=Path, help="dataset folder")
    info.add_argument("--json", action="store_true", help="print the summary as JSON")
    info.set_defaults(run=_run_info)

    lst = sub.add_parser("list", aliases=["ls"], help="list dataset builders", description="List dataset builders.")
    lst.set_defaults(run=_run_list)
    return parser


def _dataset_name(argv: list[str]) -> str | None:
    """The DATASET positional of ``build`` (first non-option after it), if present."""
    if not argv or argv[0] != "build":
        return None
    takes_value = {"--src", "--out", "--seed"}
    i = 1
    while i < len(argv):
        a = argv[i]
        if a in takes_value:
            i += 2
            continue
        if not a.startswith("-"):
            return a
        i += 1
    return None


def _add_builder_options(group: argparse._ArgumentGroup, fn: Callable[..., Any]) -> list[str]:
    """Add ``--name`` options for ``fn``'s own keyword parameters; returns their parameter names.

    A parameter annotated ``Annotated[type, "help text"]`` gets that help text.
    """
    try:
        hints = typing.get_type_hints(fn, include_extras=True)
    except Exception:  # unresolvable annotations: fall back to strings
        hints = {}
    names = []
    for p in inspect.signature(fn).parameters.values():
        if p.name in _COMMON or p.kind not in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD):
            continue
        flag = "--" + p.name.replace("_", "-")
        hint = hints.get(p.name, str)
        about = next((m for m in getattr(hint, "__metadata__", ()) if isinstance(m, str)), "")
        typ = _scalar_type(getattr(hint, "__origin__", hint) if about else hint)
        required = p.default is inspect.Parameter.empty
        default = None if required else p.default
        shown = "" if default in ("", None) else f"(default: {default})"
        text = " ".join(t for t in (about, shown) if t)
        if typ is bool:
            group.add_argument(
                flag,
                dest=f"opt_{p.name}",
                action=argparse.BooleanOptionalAction,
                default=default,
                required=required,
                help=text,
            )
        else:
            group.add_argument(
                flag,
                dest=f"opt_{p.name}",
                type=_SCALARS.get(typ, str),
                default=default,
                required=required,
                metavar=p.name.upper(),
                help=text,
            )
        names.append(p.name)
    return names


def _scalar_type(annotation: Any) -> type:
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if args and typing.get_origin(annotation) in (typing.Union, types.UnionType):
        return _scalar_type(args[0])
    return annotation if isinstance(annotation, type) and (annotation in _SCALARS or annotation is bool) else str


def _run_build(args: argparse.Namespace) -> int:
    fn = args.builder
    params = inspect.signature(fn).parameters
    kwargs: dict[str, Any] = {f: getattr(args, f"opt_{f}") for f in args.builder_options}
    kwargs["out_dir"] = args.out
    srcs: list[Path] = args.src or []
    for s in srcs:
        if not s.exists():
            raise InputFileError("source path does not exist", path=s)
    if "sources" in params or "src" in params:
        key = "sources" if "sources" in params else "src"
        if not srcs and params[key].default is inspect.Parameter.empty:
            raise ConfigError(f"--src is required for the {args.dataset!r} builder (the folder of your source copy)")
        if key == "src" and len(srcs) > 1:
            raise ConfigError(f"the {args.dataset!r} builder takes one --src, got {len(srcs)}")
        if srcs:
            kwargs[key] = srcs if key == "sources" else srcs[0]
    elif srcs:
        raise ConfigError(f"the {args.dataset!r} builder takes no --src")
    if args.seed is not None:
        if "seed" not in params:
            raise ConfigError(f"the {args.dataset!r} builder takes no --seed")
        kwargs["seed"] = args.seed
    for flag in ("overwrite", "progress"):
        if flag in params:
            kwargs[flag] = getattr(args, flag)
    try:
        out = Path(fn(**kwargs))
    except KeyboardInterrupt:
        from motioncraft.data.store import partial_dir_of

        print(
            f"{PROG}: interrupted; finished sequences are kept in {partial_dir_of(args.out)} — run the same "
            "command again to resume",
            file=sys.stderr,
        )
        raise
    from motioncraft.data.store import MotionStore

    store = MotionStore.open(out)
    total = store.summary()["counts"]["total"]
    print(f"built {out}: {total['sequences']} sequences, {total['minutes']:.1f} minutes of motion")
    _print_conversion_report(store.manifest.get("conversion"))
    return 0


def _print_conversion_report(report: Any, limit: int = 5) -> None:
    """What a converter skipped or noted (the manifest's ``conversion``): one line per reason, a few examples."""
    if not isinstance(report, dict) or not report.get("counts"):
        return
    print("skipped or noted (full lists in manifest.json under 'conversion'):")
    for reason, count in report["counts"].items():
        examples = [str(x) for x in report.get(reason, [])][:limit]
        more = f" (+{count - len(examples)} more)" if examples and count > len(examples) else ""
        print(f"  {reason.replace('_', ' ')}: {count}" + (f" — {'; '.join(examples)}{more}" if examples else ""))


def _run_info(args: argparse.Namespace) -> int:
    from motioncraft.data.store import MotionStore

    summary = MotionStore.open(args.dir).summary()
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        _print_summary(summary)
    return 0


def _run_list(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.table import Table

    from motioncraft.data.builders import BUILDERS, builder_available

    table = Table(title="dataset builders")
    for col in ("name", "function", "available"):
        table.add_column(col)
    for name, ref in sorted(BUILDERS.items()):
        table.add_row(name, ref, "yes" if builder_available(name) else "not yet")
    Console().print(table)
    return 0


def _print_summary(s: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console()
    console.print(f"[bold]{s['name']}[/bold]  {s['path']}")
    if s["description"]:
        console.print(s["description"])
    console.print(f"licence: {'; '.join(s['licences']) or 'unknown'}")
    console.print(
        f"format {s['format_version']}, built {s['created']} by MotionCraft {s['library_version']}, "
        f"{s['frame_dim']} values at {s['fps']:g} fps"
    )
    splits = Table(title="splits")
    for col in ("split", "sequences", "frames", "minutes"):
        splits.add_column(col, justify="right" if col != "split" else "left")
    for name, c in s["counts"].items():
        splits.add_row(name, str(c["sequences"]), str(c["frames"]), f"{c['minutes']:.1f}")
    console.print(splits)
    if s["modalities"]:
        mods = Table(title="condition features")
        for col in ("modality", "dims", "rate (Hz)"):
            mods.add_column(col)
        for name, m in s["modalities"].items():
            mods.add_row(name, str(m["feature_dim"]), f"{m['rate']:g}")
        console.print(mods)
    else:
        console.print("condition features: none")
    parts = ", ".join(f"{p} {frac:.0%}" for p, frac in s["present_parts"].items())
    console.print(f"present body parts (share of sequences): {parts}")
    console.print(f"sequences with audio: {s['audio_sequences']}")
    if s["caption_examples"]:
        console.print("caption examples:")
        for c in s["caption_examples"]:
            console.print(f"  - {c}", markup=False)


if __name__ == "__main__":
    from motioncraft.cli.errors import run_guarded

    sys.exit(run_guarded(main, sys.argv[1:]))
