"""Does the model walk because of the words that mean walking? Root travel of a model per phrasing of a prompt.

    python benchmarks/bench_phrasing.py --model OUT/runs/t2m/model [--seconds 6] [--seeds 3] [--cleanup smooth]
        [PROMPT ...]

Each prompt is generated for ``--seconds`` with seeds ``0..N-1`` (50 DDIM steps, the default guidance) and
scored with the metrics of ``motioncraft eval`` (:mod:`motioncraft.evaluation.metrics.sanity`): root travel
(m, first to last frame on the ground plane), root step (cm/frame, 3-D), and its vertical part, root bob
(cm/frame), and the mean angular speed (rad/s) of the body joints, of the legs' and of the arms' (the joint
groups ``left_leg``+``right_leg`` and ``left_arm``+``right_arm``: a walker that glides has its legs still). The
seed spread is how far the seeds' motions lie apart: the mean distance (cm) of each seed's 22 body joints from
the seeds' mean, over frames (0 when every seed gives the same motion). ``--cleanup`` applies ``generate``'s
cleanups (repeat it; the quick start uses ``smooth`` and ``floor``). The default prompts are the quick start's
former one-caption walk prompt, paraphrases of it with and without the step count every synthetic walking caption
names, and two that should not travel (benchmarks/RESULTS.md, "Why the walker does not walk: the words", "The
walker's legs").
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
    parser.add_argument("--cleanup", action="append", default=None, help="a cleanup of generate (repeatable)")
    args = parser.parse_args()

    from motioncraft.evaluation.metrics.sanity import body_angular_speeds, root_bobs, root_steps, root_travel
    from motioncraft.generation.pipeline import MotionCraft
    from motioncraft.skeleton.fk import joint_positions
    from motioncraft.skeleton.kinematic_tree import JOINT_GROUPS

    # body_angular_speeds covers the 21 body joints after the pelvis: SMPL-X joint j is column j - 1
    limbs = {
        name: [j - 1 for side in ("left", "right") for j in JOINT_GROUPS[f"{side}_{name}"]] for name in ("leg", "arm")
    }
    pipeline = MotionCraft.load(args.model, [], device=args.device)
    cleaned = f", cleanup {','.join(args.cleanup)}" if args.cleanup else ""
    print(f"# Root travel per phrasing: `{args.model}`, {args.seconds:g} s, seeds 0-{args.seeds - 1}{cleaned}\n")
    print(
        "| prompt | root travel (m), mean | per seed | root step (cm/frame) | root bob (cm/frame) "
        "| body ang. speed (rad/s) | legs | arms | seed spread (cm) |"
    )
    print("|:--|--:|:--|--:|--:|--:|--:|--:|--:|")
    for prompt in args.prompts or PROMPTS:
        motions = torch.stack(
            [
                pipeline.generate(
                    prompt, seconds=args.seconds, seed=seed, steps=args.steps, cleanup=args.cleanup
                ).data.double()
                for seed in range(args.seeds)
            ]
        )
        travel = root_travel(motions)
        step = root_steps(motions)[0].mean() * 100
        bob = root_bobs(motions)[0].mean() * 100
        speeds = body_angular_speeds(motions)[0]
        legs, arms = (speeds[..., limbs[name]].mean() for name in ("leg", "arm"))
        joints = joint_positions(motions)[..., JOINT_GROUPS["body"], :]  # (seeds, F, 22, 3)
        spread = torch.linalg.vector_norm(joints - joints.mean(0), dim=-1).mean() * 100
        seeds = ", ".join(f"{v:.2f}" for v in travel.tolist())
        print(
            f"| {prompt} | {travel.mean():.2f} | {seeds} | {step:.3f} | {bob:.3f} | {speeds.mean():.3f} | {legs:.3f} "
            f"| {arms:.3f} | {spread:.1f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
