"""A distilled few-step backbone against its 50-step teacher: quality, speed, and a teacher's branch re-attached.

    python benchmarks/bench_distill.py --teacher T/model --data D --evaluator E [--branch S/branch] --work runs/distill

Every stage is a documented ``motioncraft`` command, skipped when its output exists (a stopped run resumes;
``--dry-run`` prints them):

1. ``motioncraft fit --recipe distill/consistency-synth model.teacher=T`` (``--distill-steps`` steps);
2. ``motioncraft eval --task t2m``: the teacher at DDIM-50 (the reference interval) and DDIM-4, the student at
   its own default (consistency, 4 steps) and at 2 and 1 steps;
3. with ``--branch`` (a speech branch trained on the teacher): ``eval --task s2g`` of the teacher + branch at
   DDIM-50, of the student + the same branch, re-attached unchanged, at its default, and of the student alone
   (``--text-only``: what the branch adds on the student);
4. the wall time of one 10 s text generation in this process, teacher DDIM-50 vs. student default,
   interleaved, median of ``--timing-repeats``.

Prints each row's R-Precision top-3 and FID (mean ± 95 % interval over the repeats) and whether it lies inside
the teacher's DDIM-50 interval, and for S2G the beat alignment and FID.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path
from typing import Any

from stages import Stages


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--teacher", type=Path, required=True, help="the stage-1 bundle to distil (<run>/model)")
    parser.add_argument("--data", type=Path, required=True, help="the built synthetic dataset")
    parser.add_argument("--evaluator", type=Path, required=True, help="the T2M evaluator (recipe eval/synth-cpu)")
    parser.add_argument("--branch", type=Path, default=None, help="a speech branch trained on the teacher")
    parser.add_argument("--work", type=Path, default=Path("runs/distill"), help="folder for every run and result")
    parser.add_argument("--distill-steps", type=int, default=600, help="distillation training steps (default 600)")
    parser.add_argument("--repeats", type=int, default=3, help="generation repeats per eval (default 3)")
    parser.add_argument("--max-frames", type=int, default=120, help="T2M frames scored per clip (default 120)")
    parser.add_argument("--timing-repeats", type=int, default=3, help="timed generations per model (default 3)")
    parser.add_argument("--dry-run", action="store_true", help="print the commands, run nothing")
    args = parser.parse_args()

    work = args.work.resolve()
    teacher, data = args.teacher.resolve(), args.data.resolve()
    student = work / "student" / "model"
    stage = Stages(work, dry_run=args.dry_run)

    stage(
        "distill",
        student,
        [
            "fit",
            "--recipe",
            "distill/consistency-synth",
            f"model.teacher={teacher}",
            f"data.data_dir={data}",
            f"trainer.default_root_dir={work / 'student'}",
            f"trainer.max_steps={args.distill_steps}",
            "trainer.enable_progress_bar=false",
        ],
    )
    protocol = ["--data", str(data), "--repeats", str(args.repeats), "--no-progress", "--device", "cpu"]
    t2m = [
        *protocol,
        "--task",
        "t2m",
        "--evaluator",
        str(args.evaluator.resolve()),
        "--max-frames",
        str(args.max_frames),
    ]
    rows: dict[str, list[str]] = {
        "teacher ddim 50": ["--model", str(teacher), *t2m, "--sampler", "ddim", "--steps", "50"],
        "teacher ddim 4": ["--model", str(teacher), *t2m, "--sampler", "ddim", "--steps", "4"],
        "student consistency 4 (default)": ["--model", str(student), *t2m],
        "student consistency 2": ["--model", str(student), *t2m, "--steps", "2"],
        "student consistency 1": ["--model", str(student), *t2m, "--steps", "1"],
    }
    if args.branch is not None:
        s2g = [*protocol, "--task", "s2g", "--branch", str(args.branch.resolve())]
        rows["s2g: teacher + branch, ddim 50"] = ["--model", str(teacher), *s2g, "--sampler", "ddim", "--steps", "50"]
        rows["s2g: student + teacher's branch (re-attached), default"] = ["--model", str(student), *s2g]
        rows["s2g: student, text only (no branch), default"] = [
            "--model",
            str(student),
            *[f for f in s2g if f not in ("--branch", str(args.branch.resolve()))],
            "--text-only",
        ]
    results: dict[str, Path] = {}
    for i, (label, flags) in enumerate(rows.items()):
        out = work / "eval" / f"row{i}"
        results[label] = out / "results.json"
        stage(f"eval-row{i}", results[label], ["eval", *flags, "--label", label, "--out", str(out)])
    if args.dry_run:
        return

    print(f"\nmachine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs; torch threads default")
    reference = _metrics(results["teacher ddim 50"])
    lo_hi = {k: _interval(reference[k]) for k in ("top3", "fid")}
    print(f"{'row':<58} {'top-3':>16} {'FID':>16}  inside DDIM-50's interval (top-3, FID)")
    for label, path in results.items():
        if label.startswith("s2g"):
            continue
        m = _metrics(path)
        inside = [_inside(m[k]["mean"], lo_hi[k]) for k in ("top3", "fid")]
        print(f"{label:<58} {_fmt(m['top3']):>16} {_fmt(m['fid']):>16}  {inside[0]}, {inside[1]}")
    for label, path in results.items():
        if not label.startswith("s2g"):
            continue
        m = _metrics(path)
        beat = next((k for k in m if "beat" in k.lower()), None)
        shown = f"{beat} {_fmt(m[beat])}" if beat else ""
        print(f"{label:<58} FID {_fmt(m.get('fid', {}))}  {shown}")
    _timing(teacher, student, args.timing_repeats)


def _metrics(path: Path) -> dict[str, dict[str, Any]]:
    results = json.loads(path.read_text())
    return results["rows"][1]["metrics"]


def _interval(summary: dict[str, Any]) -> tuple[float, float]:
    mean, half = summary["mean"], summary["ci95"] or 0.0
    return mean - half, mean + half


def _inside(value: float | None, bounds: tuple[float, float]) -> str:
    return "n/a" if value is None else ("yes" if bounds[0] <= value <= bounds[1] else "no")


def _fmt(summary: dict[str, Any]) -> str:
    mean, half = summary.get("mean"), summary.get("ci95")
    if mean is None:
        return "n/a"
    return f"{mean:.3f}" + (f" ± {half:.3f}" if half else "")


def _timing(teacher: Path, student: Path, repeats: int) -> None:
    """One 10 s text generation per model, interleaved (after a warm-up of each), median wall seconds."""
    import motioncraft

    models = {
        "teacher ddim 50": motioncraft.load(teacher, device="cpu"),
        "student": motioncraft.load(student, device="cpu"),
    }
    for mc in models.values():
        mc.generate("a person walks forward", seconds=2.0, seed=0)
    times: dict[str, list[float]] = {name: [] for name in models}
    for r in range(repeats):
        for name, mc in models.items():
            start = time.perf_counter()
            motion = mc.generate("a person walks forward", seconds=10.0, seed=r)
            times[name].append(time.perf_counter() - start)
    for name, values in times.items():
        mc = models[name]
        sampler, steps = mc.sampling
        print(f"10 s of motion, {name} ({sampler} {steps}): median {statistics.median(values):.2f} s of {values}")
    ratio = statistics.median(times["student"]) / statistics.median(times["teacher ddim 50"])
    print(f"student / teacher wall time: {ratio:.3f} (frames {motion.num_frames})")


if __name__ == "__main__":
    main()
