"""``motioncraft fit|validate|test --recipe NAME [key=value ...]``: the command line of
:func:`motioncraft.training.lightning_cli.execute` (recipes, overrides and interpolations are explained there)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from motioncraft.cli.parsing import CommandParser
from motioncraft.training.lightning_cli import execute

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.plugins.registry import Registry


def fit(argv: list[str], *, registry: Registry | None = None) -> int:
    """``motioncraft fit``: train."""
    return run("fit", argv, registry=registry)


def validate(argv: list[str], *, registry: Registry | None = None) -> int:
    """``motioncraft validate``: one pass over the validation split."""
    return run("validate", argv, registry=registry)


def test(argv: list[str], *, registry: Registry | None = None) -> int:
    """``motioncraft test``: one pass over the test split."""
    return run("test", argv, registry=registry)


def run(subcommand: str, argv: list[str], *, registry: Registry | None = None) -> int:
    """Parse MotionCraft's own flags, then run the trainer's ``subcommand`` on the recipe (:func:`execute`).

    ``registry`` is the command's plugin registry (default: discovered once here).
    """
    parser = CommandParser(
        prog=f"motioncraft {subcommand}",
        description=f"Run Lightning's '{subcommand}' on a recipe. Extra arguments are overrides: "
        "key=value (e.g. trainer.max_steps=100 model.lr=1e-4 data.data_dir=data/synth) or --key value. "
        "They are merged before the recipe's ${...} interpolations are resolved, so "
        "trainer.default_root_dir=DIR moves every ${trainer.default_root_dir}/... path.",
        epilog="Any LightningCLI option also works, e.g. --trainer.strategy=ddp --trainer.devices=2. "
        "'motioncraft recipes ls' lists the recipes.",
        add_help=True,
    )
    parser.add_argument("--recipe", required=True, help="recipe name (see 'motioncraft recipes ls') or a .yaml path")
    parser.add_argument(
        "--ckpt-path", default=None, help="checkpoint to resume from, or 'last' for the run's latest checkpoint"
    )
    parser.add_argument(
        "--allow-any-class",
        action="store_true",
        help="let the recipe instantiate classes from packages outside the allow-list",
    )
    parser.add_argument(
        "--print-config",
        action="store_true",
        help="print the configuration (overrides merged, interpolations resolved) and exit",
    )
    args, rest = parser.parse_known_args(argv)

    return execute(
        subcommand,
        args.recipe,
        rest,
        allow_any_class=args.allow_any_class,
        ckpt_path=args.ckpt_path,
        print_config=args.print_config,
        registry=registry,
    )
