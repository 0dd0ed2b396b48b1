"""Motion-sanity figures of a model against the ground truth: does it walk when told to, hold still when it speaks?

    python benchmarks/bench_sanity.py --model OUT/runs/t2m/model \\
        --speech-branch OUT/runs/s2g-synth/branch --music-branch OUT/runs/m2d-synth/branch \\
        --data OUT/data/synth [--results OUT/results] [--max-samples 32] [--repeats 1]

Two tables, both with the metrics of ``motioncraft eval`` (:mod:`motioncraft.evaluation.sanity`):

1. **Test split**, scored by the code of ``motioncraft eval --sanity-only`` (``evaluate(..., sanity_only=True)``):
   text-to-motion from the captions, speech-to-gesture with the speech branch, music-to-dance with the music
   branch, each with its ground-truth row, and the t2m "walk forward" travel group.
2. **The quick start's examples** (``motioncraft quickstart``): the walk prompt for 6 s, the first test speech
   clip with "a person is giving a speech", the first test music clip. ``--results`` reads the ``motion.npz``
   files the quick start wrote; without it they are generated the same way (``--seed``, ``--steps``). Each is
   scored against its task's ground-truth row of table 1 (same floor; energy = its mean joint speed over the
   test split's), and the text example's travel against the median travel of the *training* clips whose
   first action is "walk forward" (whole clips).
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path
from typing import Any

import torch

#: the quick start's text prompt, seconds and speech caption (``motioncraft.cli.quickstart``)
TEXT_PROMPT = "a person walks forward and waves with the right hand"
TEXT_SECONDS = 6.0
SPEECH_CAPTION = "a person is giving a speech"
WALK_GROUP = "walk forward"
#: the figures printed for each example, in order (energy ratios are computed against the test split's speeds)
EXAMPLE_KEYS = (
    "root_travel",
    "root_step",
    "root_jitter",
    "body_angular_speed",
    "joint_jerk",
    "foot_skating",
    "penetration",
    "penetration_frames",
    "energy_body",
    "energy_hands",
)
TASKS = (("t2m", "text", None), ("s2g", "speech", "speech_branch"), ("m2d", "music", "music_branch"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", type=Path, required=True, help="stage-1 model folder")
    parser.add_argument("--speech-branch", type=Path, default=None, help="speech branch folder (s2g rows)")
    parser.add_argument("--music-branch", type=Path, default=None, help="music branch folder (m2d rows)")
    parser.add_argument("--data", type=Path, required=True, help="built synthetic dataset")
    parser.add_argument("--results", type=Path, default=None, help="the quick start's results folder to score")
    parser.add_argument("--max-samples", type=int, default=None, help="test items per task (default: all)")
    parser.add_argument("--repeats", type=int, default=1, help="generation repeats of the test-split rows")
    parser.add_argument("--steps", type=int, default=50, help="DDIM steps (default 50, as the quick start)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args()

    from motioncraft.data.store import MotionStore
    from motioncraft.evaluation.report import format_number, format_summary, sanity_table
    from motioncraft.evaluation.runner import EvalSettings, evaluate
    from motioncraft.generation.pipeline import MotionCraft

    store = MotionStore.open(args.data)
    print(f"# Motion sanity: `{args.model}` on `{store.name}` ({platform.processor() or platform.machine()}, "
          f"torch {torch.__version__}, {torch.get_num_threads()} threads)\n")
    print(f"## 1. Test split (the code of `motioncraft eval --sanity-only`), {args.repeats} repeat(s), "
          f"{args.steps} DDIM steps, seed {args.seed}\n")
    results: dict[str, dict[str, Any]] = {}
    pipelines: dict[str, Any] = {}
    for task, name, branch_arg in TASKS:
        branch = getattr(args, branch_arg) if branch_arg else None
        if branch_arg and branch is None:
            print(f"### {task}: skipped (no --{branch_arg.replace('_', '-')})\n")
            continue
        pipelines[name] = MotionCraft.load(args.model, [branch] if branch else [], device=args.device)
        settings = EvalSettings(task=task, repeats=args.repeats, steps=args.steps, seed=args.seed,
                                max_samples=args.max_samples, sanity_only=True, label=f"generated ({name})")
        started = time.perf_counter()
        results[name] = out = evaluate(pipelines[name], store, settings)
        print(f"### {task} ({name}): {out['num_samples']} test items, {time.perf_counter() - started:.0f} s\n")
        print(sanity_table(out) + "\n")
        walk = next((g for g in out["sanity"].get("travel", {}).get("groups", []) if g["group"] == WALK_GROUP), None)
        if walk is not None:
            print(f"Test clips whose first action is '{WALK_GROUP}' ({walk['num_clips']}): median travel GT "
                  f"{format_number(walk['gt_median'])} m, generated {format_summary(walk['generated_median'])} m; "
                  f"travel ratio over travelling groups {format_summary(out['rows'][1]['metrics']['travel_ratio'])}\n")

    print("## 2. The quick start's examples" + (f" (`{args.results}`)" if args.results else " (generated here)") + "\n")
    examples = _examples(args, store, pipelines)
    _example_table(examples, results)
    if "text" in examples:
        travels = _train_travels(store, WALK_GROUP)
        if travels:
            median = float(torch.tensor(travels).quantile(0.5))
            text = float(_score(examples["text"], results["text"])["root_travel"])
            print(f"\nText example '{TEXT_PROMPT}' ({examples['text'].shape[0] / 30:.1f} s): root travel "
                  f"{text:.2f} m; the {len(travels)} training clips whose first action is '{WALK_GROUP}': "
                  f"median {median:.2f} m (min {min(travels):.2f}, max {max(travels):.2f}); ratio {text / median:.2f}")


def _examples(args: argparse.Namespace, store: Any, pipelines: dict[str, Any]) -> dict[str, torch.Tensor]:
    """The quick start's three motions ``(F, 322)``: read from ``--results`` or generated like the quick start."""
    from motioncraft.motion.motion import Motion

    if args.results is not None:
        out = {}
        for name in ("text", "speech", "music"):
            path = args.results / name / "motion.npz"
            if path.is_file():
                out[name] = Motion.load(path).data.double()
        return out
    clips = _test_clips(store)
    inputs = {
        "text": {"text": TEXT_PROMPT, "seconds": TEXT_SECONDS},
        "speech": {"text": SPEECH_CAPTION, "speech": clips.get("speech")},
        "music": {"music": clips.get("music")},
    }
    out = {}
    for name, kwargs in inputs.items():
        if name in pipelines and all(v is not None for v in kwargs.values()):
            motion = pipelines[name].generate(**kwargs, seed=args.seed, steps=args.steps)
            out[name] = motion.data.double().cpu()
    return out


def _test_clips(store: Any) -> dict[str, Path]:
    """The first test-split speech and music recordings (the quick start's inputs)."""
    found: dict[str, Path] = {}
    for i, seq in enumerate(store):
        path = store.audio_path(i)
        if seq.split == "test" and path is not None:
            for modality in seq.features:
                found.setdefault(modality, path)
    return found


def _score(motion: torch.Tensor, task_results: dict[str, Any]) -> dict[str, float | None]:
    """One example's sanity values on its task's floor; energy against the test split's mean joint speeds."""
    from motioncraft.evaluation.sanity import score_motions

    sanity = task_results["sanity"]
    scores = score_motions([motion], floor=sanity["floor_y"])
    values, _, _ = scores.compute(EXAMPLE_KEYS)
    energy = scores.energy.compute()
    for part in ("body", "hands"):
        gt = sanity["gt_speed"][part]
        values[f"energy_{part}"] = None if gt is None else float(energy[f"speed_{part}_generated"]) / gt
    return values


def _example_table(examples: dict[str, torch.Tensor], results: dict[str, dict[str, Any]]) -> None:
    from motioncraft.evaluation.report import format_number
    from motioncraft.evaluation.sanity import SANITY_METRICS

    names = [n for n in ("text", "speech", "music") if n in examples and n in results]
    scored = {n: _score(examples[n], results[n]) for n in names}
    gt = {n: next(r for r in results[n]["rows"] if r["kind"] == "real")["metrics"] for n in names}
    header = ["Metric", *(h for n in names for h in (f"{n} example", f"{n} GT (test)"))]
    print("| " + " | ".join(header) + " |")
    print("|:--|" + "--:|" * (len(header) - 1))
    for key in EXAMPLE_KEYS:
        cells = []
        for n in names:
            cells += [format_number(scored[n][key]), format_number((gt[n].get(key) or {}).get("mean"))]
        print(f"| {SANITY_METRICS[key].header} | " + " | ".join(cells) + " |")


def _train_travels(store: Any, group: str) -> list[float]:
    """Root travel (m) of every whole training clip in travel group ``group``."""
    from motioncraft.evaluation.metrics.sanity import root_travel
    from motioncraft.evaluation.sanity import travel_group

    out = []
    for info in store.split("train"):
        if info.captions and travel_group(info) == group:
            motion = torch.as_tensor(store.motion(info), dtype=torch.float64)[None]
            out.append(float(root_travel(motion)[0]))
    return out


if __name__ == "__main__":
    main()
