"""``motioncraft eval --model DIR [--branch DIR ...] --evaluator DIR --data DIR --out DIR``: score a model on MC-Bench.

Generates over a dataset split and computes every metric of the task (T2M: R-Precision top-1/2/3, FID,
Diversity, MM-Dist; --modality NAME: the metrics the installed NAME plugin's spec names, from FID_H, FID_B,
Diversity, Face L2 and Beat Align, plus its own metrics) for each repeat, and the motion-sanity metrics of every task (root travel, root step and jitter, body angular
speed, joint jerk, foot skating, ground penetration, motion energy against the ground truth; t2m: root travel per
action), then writes ``results.json`` and ``results.md`` (mean ± 95% confidence interval, Student's t, with the
ground-truth row and the sample count of every figure) into ``--out``. ``--sanity-only`` scores only the
motion-sanity metrics, which need no evaluator. ``--constraints`` scores the constraints instead (keyframes,
in-betweening, part edit, root path, joint target, each taken from the split's own text clips: their errors, the
jerk at the constraint seams against the interior, foot skating) and writes ``constraints.json`` and
``constraints.md``.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import typing
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from motioncraft.cli.errors import PROG, run_guarded
from motioncraft.cli.parsing import ConfigErrorParser

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.plugins.registry import Registry

NAME = f"{PROG} eval"


def add_protocol_arguments(
    parser: argparse.ArgumentParser, *, overwrite_help: str = "replace existing results in --out"
) -> None:
    """The protocol flags shared with ``motioncraft ablate``."""
    from motioncraft.diffusion.guidance import DEFAULT_GUIDANCE_FORM, GUIDANCE_FORMS
    from motioncraft.motion.cleanup import CLEANUPS

    group = parser.add_argument_group("protocol")
    group.add_argument("--split", default="test", help="dataset split to score (default test)")
    group.add_argument(
        "--repeats", type=int, default=20, help="generation runs, each with its own seed (default 20, as the paper)"
    )
    group.add_argument(
        "--steps", type=int, default=None, help="sampler steps (default: the model's: 50, or a distilled model's own)"
    )
    group.add_argument(
        "--sampler",
        default=None,
        help="ddim, ddpm, dpmpp (DPM-Solver++ 2M) or consistency (a distilled model); default: the model's "
        "(ddim, or what a distilled model records)",
    )
    group.add_argument("--seed", type=int, default=0, help="seed of the first repeat; repeat r uses seed + r")
    group.add_argument("--batch-size", type=int, default=32, help="prompts per sampler call (default 32)")
    group.add_argument("--max-samples", type=int, default=None, help="score only the first N items of the split")
    group.add_argument("--min-frames", type=int, default=40, help="T2M: shortest clip scored (default 40)")
    group.add_argument("--max-frames", type=int, default=196, help="T2M: frames scored per clip (default 196)")
    group.add_argument("--device", default=None, help="cpu, cuda, cuda:1, ... (default: cuda when available)")
    group.add_argument(
        "--precision",
        default="fp32",
        choices=["fp32", "bf16"],
        help="generation precision: bf16 = bfloat16 autocast (default fp32)",
    )
    group.add_argument(
        "--guidance",
        default=None,
        help="constant guidance weights by condition, as `motioncraft generate --guidance`, e.g. text=2.5 "
        "(default: the model's; text: the authors' schedule 1 + 6.5 t/T)",
    )
    group.add_argument(
        "--guidance-form",
        default=DEFAULT_GUIDANCE_FORM,
        choices=list(GUIDANCE_FORMS),
        help=f"--modality: how text and the control are guided together (default {DEFAULT_GUIDANCE_FORM})",
    )
    group.add_argument(
        "--cleanup",
        action="append",
        default=None,
        choices=list(CLEANUPS),
        help="post-process every generated motion before scoring, as `motioncraft generate --cleanup` (repeatable)",
    )
    parser.add_argument("--overwrite", action="store_true", help=overwrite_help)
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def build_parser(registry: Registry | None = None) -> argparse.ArgumentParser:
    """The parser; its epilog lists the tasks of ``registry`` (default: the installed plugins)."""
    from motioncraft.evaluation.runner import TASKS
    from motioncraft.evaluation.sanity import sanity_metrics
    from motioncraft.plugins.registry import Registry

    registry = registry if registry is not None else Registry.discover()
    rows = [("t2m", "", TASKS["t2m"].title, TASKS["t2m"].metrics)]
    rows += [
        (spec.task_name, f"--modality {spec.name}", spec.task_title, (*spec.metrics, *spec.metric_refs))
        for spec in registry.specs().values()
    ]
    tasks = "\n".join(f"  {name:<4} {flag:<20} {title}: {', '.join(metrics)}" for name, flag, title, metrics in rows)
    tasks += f"\n  every task also: motion sanity ({', '.join(sanity_metrics(None))}; travel_ratio: t2m only)"
    parser = ConfigErrorParser(
        prog=NAME,
        description=__doc__.split("\n\n", 1)[1].strip().replace("``", ""),
        epilog=f"tasks and their metrics:\n{tasks}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        allow_abbrev=False,
    )
    parser.add_argument("--model", type=Path, required=True, metavar="DIR", help="stage-1 model bundle folder")
    parser.add_argument(
        "--branch",
        type=Path,
        action="append",
        default=[],
        metavar="DIR",
        help="control branch folder (repeatable); --modality NAME needs a branch trained with the NAME plugin",
    )
    parser.add_argument(
        "--evaluator",
        type=Path,
        default=None,
        metavar="DIR",
        help="text-motion evaluator folder (needed by t2m unless --sanity-only; trained on the same dataset)",
    )
    parser.add_argument("--data", type=Path, required=True, metavar="DIR", help="built dataset folder")
    parser.add_argument(
        "--modality",
        default=None,
        metavar="NAME",
        help="score the task of this installed modality (its spec's metrics, windows and beats; see below)",
    )
    parser.add_argument(
        "--task",
        default="t2m",
        metavar="NAME",
        help="t2m (default), or the task name of an installed modality as an alias of --modality (listed below)",
    )
    parser.add_argument("--out", type=Path, required=True, metavar="DIR", help="folder for results.json/.md")
    parser.add_argument("--label", default="MotionCraft", help="the model's row name in the tables")
    parser.add_argument(
        "--text-only",
        action="store_true",
        help="--modality: generate from the captions only, without the control branch (the branch's reference row)",
    )
    parser.add_argument(
        "--sanity-only",
        action="store_true",
        help="score only the motion-sanity metrics (no --evaluator needed, also for t2m)",
    )
    parser.add_argument(
        "--constraints",
        action="store_true",
        help="score the constraints on the split's text clips instead of a task (no --evaluator; --max-samples: "
        "clips, default 10; --steps default 20; --sampler, --split and --seed apply; the other protocol flags do not); "
        "writes constraints.json/.md",
    )
    parser.add_argument(
        "--constraint-frames",
        type=int,
        default=180,
        metavar="N",
        help="--constraints: frames generated per clip (default 180, two windows of the quick start's model)",
    )
    parser.add_argument("--window", type=int, default=None, help="--modality: window in frames (default: its spec's)")
    parser.add_argument("--stride", type=int, default=None, help="--modality: window stride (default: its spec's)")
    add_protocol_arguments(parser)
    return parser


@contextlib.contextmanager
def progress_bar(description: str, *, enabled: bool = True) -> Iterator[Callable[[int, int], None] | None]:
    """A rich progress bar on stderr, driven by ``callback(done, total)``; ``None`` when not ``enabled``."""
    if not enabled:
        yield None
        return
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = (
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=Console(stderr=True)) as bar:
        task = bar.add_task(description, total=None)

        def update(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        yield update


def settings_from_args(args: argparse.Namespace, **fixed: typing.Any):
    """:class:`~motioncraft.evaluation.runner.EvalSettings` from the parsed protocol flags."""
    from motioncraft.cli.parsing import parse_pairs
    from motioncraft.evaluation.runner import EvalSettings

    values = {
        "split": args.split,
        "repeats": args.repeats,
        "steps": args.steps,
        "sampler": args.sampler,
        "precision": args.precision,
        "guidance": parse_pairs(args.guidance, "--guidance") or None,
        "guidance_form": args.guidance_form,
        "seed": args.seed,
        "batch_size": args.batch_size,
        "max_samples": args.max_samples,
        "min_frames": args.min_frames,
        "max_frames": args.max_frames,
        "cleanup": tuple(args.cleanup or ()),
    }
    return EvalSettings(**{**values, **fixed})


def main(argv: list[str], *, registry: Registry | None = None) -> int:
    """Run ``motioncraft eval`` with ``argv`` (the arguments after ``eval``).

    ``registry`` is the command's plugin registry (default: discovered once here).
    """
    from motioncraft.evaluation.report import check_outputs, results_table, sanity_table, write_results
    from motioncraft.evaluation.runner import evaluate
    from motioncraft.generation.pipeline import MotionCraft
    from motioncraft.plugins.registry import Registry

    registry = Registry.discover() if registry is None else registry
    args = build_parser(registry).parse_args(argv)
    if args.constraints:
        return _constraints(args, registry)
    settings = settings_from_args(
        args,
        task=args.task,
        modality=args.modality,
        label=args.label,
        window=args.window,
        stride=args.stride,
        text_only=args.text_only,
        sanity_only=args.sanity_only,
    )
    settings.resolve(registry)  # an unknown task or modality fails before anything is loaded
    check_outputs(args.out, overwrite=args.overwrite)  # before loading anything: fail fast
    pipeline = MotionCraft.load(args.model, args.branch, device=args.device, registry=registry)
    name = settings.modality or settings.task
    with progress_bar(f"{name}: GT + {settings.repeats} repeats", enabled=not args.no_progress) as tick:
        results = evaluate(pipeline, args.data, settings, evaluator=args.evaluator, progress=tick, registry=registry)
    json_path, md_path = write_results(results, args.out, overwrite=args.overwrite)
    if results["metrics"]:
        print(results_table(results))
    print(sanity_table(results))
    for note in results["notes"]:
        print(f"note: {note}")
    print(f"wrote {json_path} and {md_path}")
    return 0


def _constraints(args: argparse.Namespace, registry: Registry) -> int:
    """``--constraints``: the constraint suite (:mod:`motioncraft.evaluation.constraint_suite`)."""
    import json

    from motioncraft.errors import ConfigError
    from motioncraft.evaluation.constraint_suite import (
        ConstraintSuiteSettings,
        constraints_table,
        evaluate_constraints,
    )
    from motioncraft.evaluation.report import check_outputs
    from motioncraft.generation.pipeline import MotionCraft
    from motioncraft.io.atomic import atomic_write_text

    clips = 10 if args.max_samples is None else args.max_samples
    steps = 20 if args.steps is None else args.steps
    if clips < 2 or steps < 1:
        raise ConfigError(f"--constraints needs --max-samples >= 2 and --steps >= 1, got {clips} and {steps}")
    names = ("constraints.json", "constraints.md")
    out = check_outputs(args.out, names, overwrite=args.overwrite)
    settings = ConstraintSuiteSettings(
        split=args.split, clips=clips, frames=args.constraint_frames, steps=steps, seed=args.seed, sampler=args.sampler
    )
    pipeline = MotionCraft.load(args.model, args.branch, device=args.device, registry=registry)
    with progress_bar("constraints: clips", enabled=not args.no_progress) as tick:
        results = evaluate_constraints(pipeline, args.data, settings, progress=tick)
    table = constraints_table(results)
    out.mkdir(parents=True, exist_ok=True)
    json_path = atomic_write_text(out / names[0], json.dumps(results, indent=2) + "\n", overwrite=args.overwrite)
    md_path = atomic_write_text(out / names[1], table, overwrite=args.overwrite)
    print(table)
    print(f"wrote {json_path} and {md_path}")
    return 0


if __name__ == "__main__":
    sys.exit(run_guarded(main, sys.argv[1:]))
