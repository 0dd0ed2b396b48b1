"""``motioncraft recipes list|show|cp`` — the recipes shipped with the core and the installed plugins."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from motioncraft.cli.errors import PROG, run_guarded
from motioncraft.cli.parsing import CommandParser
from motioncraft.errors import ConfigError
from motioncraft.io.atomic import atomic_write_bytes
from motioncraft.plugins.registry import Registry
from motioncraft.recipes import find_recipe, list_recipes


def build_parser() -> argparse.ArgumentParser:
    parser = CommandParser(prog=f"{PROG} recipes", description=__doc__.splitlines()[0])
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    ls = actions.add_parser("list", aliases=["ls"], help="list every recipe with its source and description")
    ls.add_argument("--json", action="store_true", help="print a JSON list (name, path, source, description)")
    ls.set_defaults(run=_ls)
    show = actions.add_parser("show", help="print a recipe's YAML")
    show.add_argument("name", metavar="NAME", help="recipe name (see 'list') or path to a .yaml file")
    show.set_defaults(run=_show)
    cp = actions.add_parser("cp", help="copy a recipe to edit it")
    cp.add_argument("name", metavar="NAME", help="recipe name (see 'list') or path to a .yaml file")
    cp.add_argument("dest", metavar="DEST", help="destination file, or a folder (existing or ending in /)")
    cp.add_argument("--overwrite", action="store_true", help="replace DEST if it exists")
    cp.set_defaults(run=_cp)
    return parser


def main(argv: list[str], *, registry: Registry | None = None) -> int:
    """Run ``motioncraft recipes``; ``registry`` gives the plugins' recipes (default: discovered once here)."""
    args = build_parser().parse_args(argv)
    return args.run(args, Registry.discover() if registry is None else registry)


def _ls(args: argparse.Namespace, registry: Registry) -> int:
    recipes = list_recipes(registry)
    if args.json:
        rows = [
            {"name": r.name, "path": str(r.path), "source": r.source, "description": r.description} for r in recipes
        ]
        print(json.dumps(rows, indent=2))
        return 0
    if not recipes:
        print("no recipes found", file=sys.stderr)
        return 0
    from rich.console import Console
    from rich.table import Table
    from rich.text import Text

    table = Table(title="recipes", title_justify="left")
    for column in ("name", "source", "description"):
        table.add_column(column, overflow="fold")
    for r in recipes:
        table.add_row(Text(r.name, style="bold"), Text(r.source), Text(r.description))
    Console().print(table)
    return 0


def _show(args: argparse.Namespace, registry: Registry) -> int:
    path = find_recipe(args.name, registry)
    sys.stdout.write(_read_text(path))
    return 0


def _cp(args: argparse.Namespace, registry: Registry) -> int:
    source = find_recipe(args.name, registry)
    dest = Path(args.dest).expanduser()  # kept a str until here: Path() drops the trailing "/" of a new folder
    if dest.is_dir() or args.dest.endswith(("/", os.sep)):
        dest = dest / source.name
    atomic_write_bytes(dest, _read_text(source).encode("utf-8"), overwrite=args.overwrite)
    print(f"copied {source} -> {dest}", file=sys.stderr)
    return 0


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError("is not UTF-8 text", path=path) from exc
    except OSError as exc:
        raise ConfigError(f"cannot read recipe: {exc.strerror or exc}", path=path) from exc


if __name__ == "__main__":
    sys.exit(run_guarded(main, sys.argv[1:]))
