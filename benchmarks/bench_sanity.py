"""Motion-sanity figures of a model against the ground truth: does it walk when told to, hold still when it speaks?

    python benchmarks/bench_sanity.py --model OUT/runs/t2m/model \\
        --speech-branch OUT/runs/s2g-synth/branch --music-branch OUT/runs/m2d-synth/branch \\
        --data OUT/data/synth [--results OUT/results] [--test-split 32] [--repeats 1]

Every figure comes from the code of ``motioncraft eval`` (:func:`~motioncraft.evaluation.runner.evaluate` with
``sanity_only``, :mod:`motioncraft.evaluation.sanity`):

1. **Ground truth** of each task's whole test split (t2m clips, s2g 64-frame and m2d 120-frame windows): the
   ground-truth row of ``evaluate`` (run with a generator that hands back the real motions, so nothing is
   generated), its floor and mean joint speeds.
2. **The quick start's examples** (``motioncraft quickstart``): its text timeline (walk, then wave) for 6 s,
   the first test speech clip with "a person is giving a speech", the first test music clip. ``--results``
   reads the ``motion.npz`` files the quick start wrote; without it they are generated the same way
   (``--seed``, ``--steps``, the quick start's cleanups). Each is scored against its task's ground truth (same
   floor; energy = its mean joint speed over the test split's), and the text example's travel against the
   median travel of the *training* clips whose first action is "walk forward" (whole clips), and of those whose
   first caption says "walks forward" (which in the synthetic captions also describes crouch walks: "walks
   forward crouching").
3. With ``--test-split N``: the model on the first ``N`` test items of each task (``motioncraft eval
   --sanity-only --max-samples N``): text-to-motion from the captions, speech with the speech branch, music
   with the music branch, each beside its ground-truth row, and the t2m "walk forward" travel group.
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path
from typing import Any

import torch

SPEECH_CAPTION = "a person is giving a speech"
WALK_GROUP = "walk forward"
WALK_CAPTION = "walks forward"
#: the figures printed for each example, in order (energy ratios are computed against the test split's speeds)
EXAMPLE_KEYS = (
    "root_travel",
    "root_step",
    "root_bob",
    "root_jitter",
    "body_angular_speed",
    "joint_jerk",
    "foot_skating",
    "foot_lift",
    "penetration",
    "penetration_frames",
    "energy_body",
    "energy_hands",
)
TASKS = (("t2m", "text"), ("s2g", "speech"), ("m2d", "music"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", type=Path, required=True, help="stage-1 model folder")
    parser.add_argument("--speech-branch", type=Path, default=None, help="speech branch folder (s2g rows)")
    parser.add_argument("--music-branch", type=Path, default=None, help="music branch folder (m2d rows)")
    parser.add_argument("--data", type=Path, required=True, help="built synthetic dataset")
    parser.add_argument("--results", type=Path, default=None, help="the quick start's results folder to score")
    parser.add_argument(
        "--test-split",
        type=int,
        default=None,
        metavar="N",
        help="also generate the first N test items of each task and score them (table 3)",
    )
    parser.add_argument("--repeats", type=int, default=1, help="generation repeats of table 3 (default 1)")
    parser.add_argument("--steps", type=int, default=50, help="DDIM steps (default 50, as the quick start)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args()

    from motioncraft.cli.quickstart import TEXT_TIMELINE
    from motioncraft.data.store import MotionStore
    from motioncraft.evaluation.report import format_number, format_summary, sanity_table
    from motioncraft.evaluation.runner import EvalSettings, evaluate
    from motioncraft.generation.pipeline import MotionCraft

    store = MotionStore.open(args.data)
    print(
        f"# Motion sanity: `{args.model}` on `{store.name}` ({platform.processor() or platform.machine()}, "
        f"torch {torch.__version__}, {torch.get_num_threads()} threads)\n"
    )
    branches = {"text": None, "speech": args.speech_branch, "music": args.music_branch}
    tasks = [(task, name) for task, name in TASKS if name == "text" or branches[name] is not None]

    print("## 1. Ground truth: the whole test split of each task\n")
    truth: dict[str, dict[str, Any]] = {}
    for task, name in tasks:
        settings = EvalSettings(task=task, repeats=1, sanity_only=True, label="(the same motions)")
        truth[name] = evaluate(Replay(name), store, settings)
        print(
            f"### {task}: {truth[name]['num_samples']} test items, floor y = {truth[name]['sanity']['floor_y']:.4f} m\n"
        )
        print(sanity_table({**truth[name], "rows": truth[name]["rows"][:1]}) + "\n")

    pipelines: dict[str, Any] = {}
    if args.results is None or args.test_split is not None:  # something to generate
        for _, name in tasks:
            pipelines[name] = MotionCraft.load(
                args.model, [branches[name]] if branches[name] else [], device=args.device
            )
    print("## 2. The quick start's examples" + (f" (`{args.results}`)" if args.results else " (generated here)") + "\n")
    examples = _examples(args, store, pipelines)
    _example_table(examples, truth)
    if "text" in examples:
        from motioncraft.evaluation.sanity import travel_group

        text = float(_score(examples["text"], truth["text"])["root_travel"])
        timeline = ", then ".join(f"'{t}' from {at:g} s" for t, at in TEXT_TIMELINE)
        print(f"\nText example {timeline} ({examples['text'].shape[0] / 30:.1f} s): root travel {text:.2f} m")
        for what, keep in (
            (f"first action is '{WALK_GROUP}'", lambda info: travel_group(info) == WALK_GROUP),
            (f"first caption says '{WALK_CAPTION}'", lambda info: WALK_CAPTION in info.captions[0].lower()),
        ):
            travels = _train_travels(store, keep)
            if travels:
                median = float(torch.tensor(travels).quantile(0.5))
                print(
                    f"- the {len(travels)} training clips whose {what}: median travel {median:.2f} m (min "
                    f"{min(travels):.2f}, max {max(travels):.2f}); example / median {text / median:.2f}"
                )

    if args.test_split is None:
        return
    print(
        f"\n## 3. The model on the first {args.test_split} test items (`motioncraft eval --sanity-only`), "
        f"{args.repeats} repeat(s), {args.steps} DDIM steps, seed {args.seed}\n"
    )
    for task, name in tasks:
        settings = EvalSettings(
            task=task,
            repeats=args.repeats,
            steps=args.steps,
            seed=args.seed,
            max_samples=args.test_split,
            sanity_only=True,
            label=f"generated ({name})",
        )
        started = time.perf_counter()
        out = evaluate(pipelines[name], store, settings)
        print(f"### {task} ({name}): {out['num_samples']} test items, {time.perf_counter() - started:.0f} s\n")
        print(sanity_table(out) + "\n")
        walk = next((g for g in out["sanity"].get("travel", {}).get("groups", []) if g["group"] == WALK_GROUP), None)
        if walk is not None:
            print(
                f"Test clips whose first action is '{WALK_GROUP}' ({walk['num_clips']}): median travel GT "
                f"{format_number(walk['gt_median'])} m, generated {format_summary(walk['generated_median'])} m; "
                f"travel ratio over travelling groups {format_summary(out['rows'][1]['metrics']['travel_ratio'])}\n"
            )


class Replay:
    """A :class:`~motioncraft.evaluation.runner.SampleGenerator` that hands back the real motions: ``evaluate``
    then scores the ground truth alone (its generated row is the same motions)."""

    def __init__(self, name: str) -> None:
        self.modalities = () if name == "text" else (name,)

    def __call__(self, batch: Any, seed: int) -> list[torch.Tensor]:
        return [m[:n] for m, n in zip(batch["motion"], batch["num_frames"].tolist(), strict=True)]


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
    from motioncraft.cli.quickstart import CLEANUP, TEXT_SECONDS, TEXT_TIMELINE

    clips = _test_clips(store)
    inputs = {
        "text": {"text": [t for t, _ in TEXT_TIMELINE], "at": [at for _, at in TEXT_TIMELINE], "seconds": TEXT_SECONDS},
        "speech": {"text": SPEECH_CAPTION, "speech": clips.get("speech")},
        "music": {"music": clips.get("music")},
    }
    out = {}
    for name, kwargs in inputs.items():
        if name in pipelines and all(v is not None for v in kwargs.values()):
            motion = pipelines[name].generate(**kwargs, seed=args.seed, steps=args.steps, cleanup=CLEANUP)
            out[name] = motion.data.double().cpu()
    return out


def _test_clips(store: Any) -> dict[str, Path]:
    """The first test-split speech and music recordings (the quick start's inputs)."""
    from motioncraft.cli.quickstart import first_test_recordings

    return first_test_recordings(store)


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


def _train_travels(store: Any, keep: Any) -> list[float]:
    """Root travel (m) of every whole captioned training clip for which ``keep(info)`` holds."""
    import numpy as np

    from motioncraft.evaluation.metrics.sanity import root_travel

    out = []
    for info in store.split("train"):
        if info.captions and keep(info):
            motion = torch.from_numpy(np.array(store.motion(info), dtype=np.float64))[None]
            out.append(float(root_travel(motion)[0]))
    return out


if __name__ == "__main__":
    main()
