"""``motioncraft ablate --data DIR --evaluator DIR --out DIR [--rows full,static-off,...]``: the paper's ablation.

Trains every row (recipes ``ablation/<row>``: static/dynamic graph switches and model sizes) with ``fit`` on
``--data``, scores each on text-to-motion with the MC-Bench protocol, and writes ``OUT/ablation.json`` and
``OUT/ablation.md`` (rows × metrics, like the paper's table) plus each row's run and ``eval/results.*``.
Rows that already finished and were scored with the same protocol are reused, so a stopped ablation resumes.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from motioncraft.cli.errors import PROG, run_guarded
from motioncraft.cli.eval import ConfigErrorParser, add_protocol_arguments, progress_bar, settings_from_args

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.plugins.registry import Registry

NAME = f"{PROG} ablate"


def build_parser() -> argparse.ArgumentParser:
    from motioncraft.evaluation.ablation import DEFAULT_ROWS

    parser = ConfigErrorParser(
        prog=NAME,
        description=__doc__.split("\n\n", 1)[1].strip(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
        allow_abbrev=False,
    )
    parser.add_argument(
        "--list", action="store_true", help="list the shipped rows and exit (also: 'ablate list' or 'ablate ls')"
    )
    parser.add_argument("--data", type=Path, metavar="DIR", help="built dataset to train and score on")
    parser.add_argument("--evaluator", type=Path, metavar="DIR", help="text-motion evaluator trained on --data")
    parser.add_argument("--out", type=Path, metavar="DIR", help="folder for the rows' runs and the ablation table")
    parser.add_argument(
        "--rows",
        default=",".join(DEFAULT_ROWS),
        help=f"comma-separated row names, recipe .yaml files or 'all' (default {','.join(DEFAULT_ROWS)})",
    )
    parser.add_argument("--max-steps", type=int, default=None, help="training steps of every row (default: recipe's)")
    parser.add_argument(
        "overrides",
        nargs="*",
        metavar="KEY=VALUE",
        help="recipe overrides applied to every row, as for 'motioncraft fit' "
        "(e.g. model.backbone.num_layers=2 data.max_frames=120)",
    )
    add_protocol_arguments(parser, overwrite_help="retrain and re-score every row, even finished ones")
    return parser


def main(argv: list[str], *, registry: Registry | None = None) -> int:
    """Run ``motioncraft ablate`` with ``argv`` (the arguments after ``ablate``).

    ``registry`` is the plugin registry of every row's recipe, training and model (default: discovered once here).
    """
    from motioncraft.evaluation.ablation import available_rows, resolve_rows, run_ablation
    from motioncraft.evaluation.report import ABLATION_JSON, ABLATION_MD, render_ablation_markdown
    from motioncraft.plugins.registry import Registry

    parser = build_parser()
    args = parser.parse_args(argv)
    registry = Registry.discover() if registry is None else registry
    if args.list or args.overrides in (["list"], ["ls"]):  # one grammar with 'recipes list', 'plugins ls', ...
        for name, row in available_rows(registry).items():
            graphs = f"static {'on' if row.static_graph else 'off'}, dynamic {'on' if row.dynamic_graph else 'off'}"
            print(f"{name:<12} {row.size} ({row.num_layers}, {row.part_dim}), {graphs}, {row.max_steps} steps")
        return 0
    missing = [
        flag
        for flag, value in (("--data", args.data), ("--evaluator", args.evaluator), ("--out", args.out))
        if value is None
    ]
    if missing:
        parser.error(f"the following arguments are required: {', '.join(missing)}")
    if args.max_steps is not None and args.max_steps < 1:
        parser.error(f"--max-steps must be positive, got {args.max_steps}")
    bad = [token for token in args.overrides if "=" not in token or token.startswith(("-", "="))]
    if bad:
        parser.error(f"overrides must be KEY=VALUE, got {bad[0]!r}")
    settings = settings_from_args(args, task="t2m")
    rows = resolve_rows(args.rows, registry=registry)

    def bar(description: str):
        return progress_bar(description, enabled=not args.no_progress)

    ablation = run_ablation(
        rows,
        data=args.data,
        evaluator=args.evaluator,
        out_dir=args.out,
        settings=settings,
        max_steps=args.max_steps,
        overrides=args.overrides,
        overwrite=args.overwrite,
        device=args.device,
        progress=bar,
        registry=registry,
    )
    print(render_ablation_markdown(ablation))
    print(f"wrote {args.out / ABLATION_JSON} and {args.out / ABLATION_MD}")
    return 0


if __name__ == "__main__":
    sys.exit(run_guarded(main, sys.argv[1:]))
