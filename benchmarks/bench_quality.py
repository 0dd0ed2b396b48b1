"""Measured quality on the bundled synthetic dataset: every stage is a documented ``motioncraft`` command.

    python benchmarks/bench_quality.py --work runs/quality [--data DIR] [--repeats 3]

Stages (each is skipped when its output already exists, so a stopped run resumes; ``--dry-run`` prints them):

1. ``motioncraft data build synth`` (unless ``--data`` names a built dataset);
2. the evaluator, recipe ``eval/synth-cpu``;
3. the generator, the shipped small recipe ``t2m/quickstart-synth``, and the same recipe with
   ``trainer.max_steps=0`` (the untrained reference);
4. the speech and music branches (``s2g-synth``, ``m2d-synth``) on that generator;
5. ``motioncraft eval``: T2M for the trained and untrained generator, for the speed options
   (``--steps 25``, ``--steps 10``, ``--precision bf16``) and for the motion as a person sees it
   (``--cleanup smooth --cleanup floor``, with and without ``--guidance text=2.5``); S2G and M2D with each branch and ``--text-only``
   (the same backbone without the branch);
6. ``motioncraft ablate`` (static/dynamic graph rows, at the quick-start size so that a 2-core CPU trains them).

Prints the figures the issue asks for (ground-truth and generated R-Precision, FID trained vs untrained, the
branches against the backbone alone, the options' quality cost) with each run's results file.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

from stages import Stages

#: the cleanups of the rows scored as a person sees them (floor: the feet on the floor, no effect on the scores)
SMOOTH = ["--cleanup", "smooth", "--cleanup", "floor"]
#: the motion-sanity columns printed beside R-Precision and FID (the issue's bounds are on the first three)
SANITY = ("root_step", "body_angular_speed", "joint_jerk", "foot_skating", "penetration")

#: the quick-start size for the ablation rows (their recipes are Tiny: ≈ 30 min per row on 2 cores)
ABLATION_SIZE = [
    "model.backbone.num_layers=2",
    "model.backbone.part_dim=32",
    "model.backbone.ff_dim=128",
    "model.backbone.max_frames=120",
    "model.text_width=128",
    "model.text_ff_dim=512",
    "data.max_frames=120",
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--work", type=Path, default=Path("runs/quality"), help="folder for every run and result")
    parser.add_argument("--data", type=Path, default=None, help="a built synthetic dataset (default: build one)")
    parser.add_argument("--repeats", type=int, default=3, help="generation repeats per eval (default 3)")
    parser.add_argument("--steps", type=int, default=50, help="DDIM steps of the reference evals (default 50)")
    parser.add_argument("--branch-steps", type=int, default=300, help="training steps per branch (default 300)")
    parser.add_argument("--ablation-steps", type=int, default=400, help="training steps per ablation row")
    parser.add_argument("--ablation-repeats", type=int, default=2, help="generation repeats per ablation row")
    parser.add_argument("--skip-ablation", action="store_true")
    parser.add_argument("--dry-run", action="store_true", help="print the commands, run nothing")
    args = parser.parse_args()

    work = args.work.resolve()
    data = (args.data or work / "data" / "synth").resolve()
    stage = Stages(work, dry_run=args.dry_run)
    timings = stage.timings

    fit = ["fit", f"data.data_dir={data}"]
    stage("data", data, ["data", "build", "synth", "--out", str(data)])
    evaluator = work / "eval-cpu" / "evaluator"
    stage(
        "evaluator",
        evaluator,
        ["fit", "--recipe", "eval/synth-cpu", *fit[1:], f"trainer.default_root_dir={work / 'eval-cpu'}"],
    )
    model, untrained = work / "t2m" / "model", work / "t2m-untrained" / "model"
    stage(
        "generator",
        model,
        ["fit", "--recipe", "t2m/quickstart-synth", *fit[1:], f"trainer.default_root_dir={work / 't2m'}"],
    )
    stage(
        "untrained",
        untrained,
        [
            "fit",
            "--recipe",
            "t2m/quickstart-synth",
            *fit[1:],
            f"trainer.default_root_dir={work / 't2m-untrained'}",
            "trainer.max_steps=0",
        ],
    )
    branches = {}
    for modality, recipe in (("speech", "s2g-synth"), ("music", "m2d-synth")):
        branches[modality] = work / recipe / "branch"
        stage(
            recipe,
            branches[modality],
            [
                "fit",
                "--recipe",
                recipe,
                *fit[1:],
                f"model.backbone={model}",
                "data.batch_size=16",
                f"trainer.default_root_dir={work / recipe}",
                f"trainer.max_steps={args.branch_steps}",
            ],
        )

    protocol = ["--data", str(data), "--repeats", str(args.repeats), "--no-progress"]
    t2m = [*protocol, "--task", "t2m", "--evaluator", str(evaluator), "--max-frames", "120"]
    runs = {
        "t2m-trained": ["--model", str(model), *t2m, "--steps", str(args.steps), "--label", "quickstart-synth"],
        "t2m-untrained": ["--model", str(untrained), *t2m, "--steps", str(args.steps), "--label", "untrained"],
        "t2m-steps25": ["--model", str(model), *t2m, "--steps", "25", "--label", "25 steps"],
        "t2m-steps10": ["--model", str(model), *t2m, "--steps", "10", "--label", "10 steps"],
        "t2m-bf16": ["--model", str(model), *t2m, "--steps", str(args.steps), "--precision", "bf16", "--label", "bf16"],
        # what a person sees: the jitter low-passed away, and with it a constant text weight (RESULTS.md, "Jitter
        # filtered out: the smooth cleanup")
        "t2m-smooth": ["--model", str(model), *t2m, "--steps", str(args.steps), *SMOOTH, "--label", "smooth"],
        "t2m-text2.5-smooth": [
            *("--model", str(model), *t2m, "--steps", str(args.steps), *SMOOTH),
            *("--guidance", "text=2.5", "--label", "text 2.5, smooth"),
        ],
    }
    for task, modality in (("s2g", "speech"), ("m2d", "music")):
        common = ["--model", str(model), *protocol, "--task", task, "--steps", str(args.steps)]
        runs[f"{task}-branch"] = [*common, "--branch", str(branches[modality]), "--label", f"+ {modality} branch"]
        runs[f"{task}-text-only"] = [*common, "--text-only", "--label", "backbone only"]
    for name, flags in runs.items():
        out = work / "eval" / name
        stage(f"eval-{name}", out / "results.json", ["eval", *flags, "--out", str(out)])
    if not args.skip_ablation:
        out = work / "ablation"
        stage(
            "ablation",
            out / "ablation.md",
            [
                "ablate",
                "--data",
                str(data),
                "--evaluator",
                str(evaluator),
                "--out",
                str(out),
                "--max-steps",
                str(args.ablation_steps),
                "--repeats",
                str(args.ablation_repeats),
                "--max-frames",
                "120",
                "--no-progress",
                *ABLATION_SIZE,
            ],
        )
    if args.dry_run:
        return
    report(work, runs, timings, skip_ablation=args.skip_ablation)


def _metrics(path: Path) -> dict[str, dict[str, dict]]:
    results = json.loads(path.read_text())
    return {row["kind"]: row["metrics"] for row in results["rows"]}


def _fmt(metric: dict | None) -> str:
    if not metric or metric.get("mean") is None:
        return "n/a"
    ci = metric.get("ci95")
    return f"{metric['mean']:.3f}" + (f" ± {ci:.3f}" if ci is not None else "")


def _ratio(metric: dict | None, real: dict | None) -> str:
    if not metric or not real or metric.get("mean") is None or not real.get("mean"):
        return "n/a"
    return f"{metric['mean']:.3f} ({metric['mean'] / real['mean']:.2f}x)"


def report(work: Path, runs: dict, timings: list[tuple[str, float]], *, skip_ablation: bool) -> None:
    print(
        f"\n# quality on the synthetic dataset ({platform.machine()}, {os.cpu_count()} CPUs, "
        f"python {platform.python_version()}, {time.strftime('%Y-%m-%d')})"
    )
    for name, seconds in timings:
        print(f"stage {name}: {seconds:.0f} s")
    res = {name: _metrics(work / "eval" / name / "results.json") for name in runs}
    gt, trained, untrained = (
        res["t2m-trained"]["real"],
        res["t2m-trained"]["generated"],
        res["t2m-untrained"]["generated"],
    )
    print("\n## T2M (R-Precision in batches of 32, FID and MM-Dist on evaluator embeddings)")
    print("| row | top1 | top2 | top3 | FID | Div | MM-Dist |")
    print("|---|---|---|---|---|---|---|")
    t2m_rows = [("ground truth", gt), ("quickstart-synth (trained)", trained), ("untrained", untrained)] + [
        (name.removeprefix("t2m-"), res[name]["generated"])
        for name in ("t2m-steps25", "t2m-steps10", "t2m-bf16", "t2m-smooth", "t2m-text2.5-smooth")
    ]
    for label, m in t2m_rows:
        print(
            f"| {label} | "
            + " | ".join(_fmt(m.get(k)) for k in ("top1", "top2", "top3", "fid", "diversity", "mm_dist"))
            + " |"
        )
    print("\n## T2M motion sanity (ratio to the ground truth; bounds: root step within 2x, angular speed within 50 %)")
    print("| row | " + " | ".join(SANITY) + " |")
    print("|---|" + "---|" * len(SANITY))
    for label, m in t2m_rows:
        cells = [_ratio(m.get(k), gt.get(k)) for k in SANITY]
        print(f"| {label} | " + " | ".join(cells) + " |")
    ratio = trained["top3"]["mean"] / gt["top3"]["mean"]
    print(
        f"\nGT top-3 {gt['top3']['mean']:.3f} (target >= 0.9); generator top-3 / GT = {ratio:.3f} (target >= 0.8); "
        f"FID trained {trained['fid']['mean']:.3f} vs untrained {untrained['fid']['mean']:.3f}"
    )
    for task, metrics in (
        ("s2g", ("fid_h", "fid_b", "face_l2", "beat_align", "diversity")),
        ("m2d", ("fid_h", "fid_b", "diversity", "beat_align")),
    ):
        print(f"\n## {task.upper()}")
        print("| row | " + " | ".join(metrics) + " |")
        print("|---|" + "---|" * len(metrics))
        rows = [
            ("ground truth", res[f"{task}-branch"]["real"]),
            ("with branch", res[f"{task}-branch"]["generated"]),
            ("backbone only", res[f"{task}-text-only"]["generated"]),
        ]
        for label, m in rows:
            print(f"| {label} | " + " | ".join(_fmt(m.get(k)) for k in metrics) + " |")
    if not skip_ablation:
        print("\n## Ablation\n")
        print((work / "ablation" / "ablation.md").read_text())


if __name__ == "__main__":
    main()
