"""``motioncraft plugins list|doctor|new`` — what modality plugins are installed, whether they work, and a new one.

``list`` only reads the plugins' specs (plain data); ``doctor`` imports each plugin's extractor, encoder
and dataset adapter and looks for its recipes, and exits with code 2 when any check fails; ``new`` writes a
ready-to-install plugin package (see :mod:`motioncraft.plugins.scaffold`).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from motioncraft.cli.errors import PROG, run_guarded
from motioncraft.cli.parsing import CommandParser
from motioncraft.plugins.registry import DISABLE_ENV, KNOWN_MODALITIES, Check, PluginRecord, Registry, diagnose
from motioncraft.plugins.scaffold import DEFAULT_FEATURE_DIM, DEFAULT_FEATURE_RATE, create_plugin

_STATUS_STYLE = {"ok": "green", "duplicate": "yellow"}


def build_parser() -> argparse.ArgumentParser:
    parser = CommandParser(prog=f"{PROG} plugins", description=__doc__.splitlines()[0])
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    ls = actions.add_parser("list", aliases=["ls"], help="list the installed modality plugins and their status")
    ls.add_argument("--json", action="store_true", help="print a JSON list of plugin records")
    ls.set_defaults(run=_list)
    doctor = actions.add_parser("doctor", help="import every part of each plugin and report what fails")
    doctor.add_argument("names", nargs="*", metavar="NAME", help="modalities to check (default: all)")
    doctor.add_argument("--json", action="store_true", help="print the checks as JSON")
    doctor.set_defaults(run=_doctor)
    new = actions.add_parser("new", help="write a new modality plugin package motioncraft-NAME/ to start from")
    new.add_argument("name", metavar="NAME", help="modality name: 2-32 lowercase letters, digits or '_'")
    new.add_argument("--dir", type=Path, default=Path("."), help="folder to create the package in (default: .)")
    new.add_argument(
        "--feature-dim",
        type=int,
        default=DEFAULT_FEATURE_DIM,
        help=f"channels per feature frame (default {DEFAULT_FEATURE_DIM})",
    )
    new.add_argument(
        "--feature-rate",
        type=float,
        default=DEFAULT_FEATURE_RATE,
        help=f"feature frames per second (default {DEFAULT_FEATURE_RATE:g})",
    )
    new.add_argument("--description", default=None, help="one-line description of the modality")
    new.add_argument("--overwrite", action="store_true", help="replace an existing package of the same name")
    new.set_defaults(run=_new)
    return parser


def main(argv: list[str], *, registry: Registry | None = None) -> int:
    """Run ``motioncraft plugins``; ``registry`` is what list/doctor report on (default: discovered once)."""
    args = build_parser().parse_args(argv)
    return args.run(args, registry)


def _list(args: argparse.Namespace, registry: Registry | None) -> int:
    registry = Registry.discover() if registry is None else registry
    if args.json:
        print(json.dumps([r.to_dict() for r in registry.records], indent=2))
        return 0
    if not registry.records:
        print(_nothing_installed(registry), file=sys.stderr)
        return 0
    from rich.console import Console
    from rich.table import Table
    from rich.text import Text

    table = Table(title="modality plugins", title_justify="left")
    for column in ("name", "distribution", "version", "API", "status", "error"):
        table.add_column(column, overflow="fold")
    for r in registry.records:
        table.add_row(
            Text(r.name),
            Text(r.distribution or "-"),
            Text(r.version or "-"),
            Text("-" if r.api_version is None else str(r.api_version)),
            Text(str(r.status), style=_STATUS_STYLE.get(str(r.status), "red")),
            Text(r.error or ""),
        )
    Console().print(table)
    return 0


def _doctor(args: argparse.Namespace, registry: Registry | None) -> int:
    registry = Registry.discover() if registry is None else registry
    records = list(registry.records)
    if args.names:
        known = {r.name for r in records}
        for name in args.names:
            if name not in known:
                registry.get(name)  # raises PluginError with the install hint
        records = [r for r in records if r.name in args.names]
    results = [(r, diagnose(r)) for r in records]
    failed = sum(not all(c.ok for c in checks) for _, checks in results)
    if args.json:
        payload = [
            {**r.to_dict(), "checks": [{"check": c.label, "ok": c.ok, "detail": c.detail} for c in checks]}
            for r, checks in results
        ]
        print(json.dumps(payload, indent=2))
    elif not results:
        print(_nothing_installed(registry), file=sys.stderr)
    else:
        _print_checks(results, failed)
    return 2 if failed else 0


def _new(args: argparse.Namespace, registry: Registry | None) -> int:
    folder = create_plugin(
        args.name,
        args.dir,
        feature_dim=args.feature_dim,
        feature_rate=args.feature_rate,
        description=args.description,
        overwrite=args.overwrite,
    )
    print(folder)
    print(
        f"next: pip install -e {folder}  (add --no-deps if motioncraft is installed), then "
        f"'{PROG} plugins doctor {args.name}' and 'python -m pytest {folder / 'tests'}'",
        file=sys.stderr,
    )
    return 0


def _print_checks(results: list[tuple[PluginRecord, list[Check]]], failed: int) -> None:
    from rich.console import Console
    from rich.text import Text

    console = Console(soft_wrap=True)
    for record, checks in results:
        console.print(Text(f"{record.name}  ({record.provider})", style="bold"))
        for check in checks:
            mark = Text("  ✓ ", style="green") if check.ok else Text("  ✗ ", style="red")
            console.print(mark + Text(f"{check.label}: {check.detail}"))
    verdict = f"{failed} of {len(results)} plugin(s) have problems" if failed else f"all {len(results)} plugin(s) OK"
    console.print(Text(verdict, style="red" if failed else "green"))


def _nothing_installed(registry: Registry) -> str:
    if registry.discovery_disabled:
        return f"plugin discovery is disabled ({DISABLE_ENV} is set)"
    return f"no modality plugins installed; pip install {' '.join(KNOWN_MODALITIES.values())}"


if __name__ == "__main__":
    sys.exit(run_guarded(main, sys.argv[1:]))
