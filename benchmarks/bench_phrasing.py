"""Does the model walk because of the words that mean walking? Root travel of a model per phrasing of a prompt.

    python benchmarks/bench_phrasing.py --model OUT/runs/t2m/model [--seconds 6] [--seeds 3] [PROMPT ...]

Each prompt is generated for ``--seconds`` with seeds ``0..N-1`` (50 DDIM steps, the default guidance) and
scored with the metrics of ``motioncraft eval`` (:mod:`motioncraft.evaluation.metrics.sanity`): root travel
(m, first to last frame on the ground plane), root step (cm/frame, 3-D), and its vertical part, root bob
(cm/frame), and the body joints' mean angular speed (rad/s). The default prompts are the quick start's walk prompt, paraphrases of it with and without the
step count every synthetic walking caption names, and two that should not travel (benchmarks/RESULTS.md,
"Why the walker does not walk: the words").
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

PROMPTS = (
    "a person walks forward and waves with the right hand",
    "a person walks forward",
    "a person walks forward for six steps",
    "A human walks forward for six steps.",
    "A human strolls ahead.",
    "a person runs forward",
    "a person waves with the right hand",
    "a person is giving a speech",
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", type=Path, required=True, help="stage-1 model folder")
    parser.add_argument("prompts", nargs="*", help=f"prompts (default: {len(PROMPTS)} walking and still ones)")
    parser.add_argument("--seconds", type=float, default=6.0)
    parser.add_argument("--seeds", type=int, default=3, help="seeds 0..N-1 per prompt (default 3)")
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args()

    from motioncraft.evaluation.metrics.sanity import body_angular_speeds, root_bobs, root_steps, root_travel
    from motioncraft.generation.pipeline import MotionCraft

    pipeline = MotionCraft.load(args.model, [], device=args.device)
    print(f"# Root travel per phrasing: `{args.model}`, {args.seconds:g} s, seeds 0-{args.seeds - 1}\n")
    print(
        "| prompt | root travel (m), mean | per seed | root step (cm/frame) | root bob (cm/frame) | body ang. speed (rad/s) |"
    )
    print("|:--|--:|:--|--:|--:|--:|")
    for prompt in args.prompts or PROMPTS:
        motions = torch.stack(
            [
                pipeline.generate(prompt, seconds=args.seconds, seed=seed, steps=args.steps).data.double()
                for seed in range(args.seeds)
            ]
        )
        travel = root_travel(motions)
        step = root_steps(motions)[0].mean() * 100
        bob = root_bobs(motions)[0].mean() * 100
        angular = body_angular_speeds(motions)[0].mean()
        seeds = ", ".join(f"{v:.2f}" for v in travel.tolist())
        print(f"| {prompt} | {travel.mean():.2f} | {seeds} | {step:.3f} | {bob:.3f} | {angular:.3f} |", flush=True)


if __name__ == "__main__":
    main()
