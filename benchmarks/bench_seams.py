"""Window seams of long generation with and without the overlap fade: are seams as smooth as the interiors?

    python benchmarks/bench_seams.py --model runs/t2m/model [--seconds 30] [--window 64] [--overlap 16] \\
        [--steps 10,50] [--seeds 0,1,2] [--prompt "a person walks forward" ...]

Every motion is generated twice from the same seed, with ``MotionCraft.seam_fade = 0`` (the overlap imputed
alone) and at the default (its correction faded into the new frames over ``seam_fade`` frames,
``generation/constraints.py: OverlapFade``). The measure is the long-sequence test's (tests/generation/test_long.py):
the body joints' mean |v[f] - v[f-1]| (m per frame²) at each window's first new frame, against the same figure
on every other frame of the motion ("interior"). Prints per setting the seams above the interior's 99th
percentile (the issues' target: none), the seam and interior medians, and the largest seam against the p99.
"""

from __future__ import annotations

import argparse
import json
import platform
from pathlib import Path

import numpy as np
import torch
from bench_stream import velocity_jumps

PROMPTS = ("a person walks forward", "a person waves with both hands", "a person is giving a speech")


def seams_and_interior(pipe, prompt: str, seconds: float, window: int, overlap: int, steps: int, seed: int):
    from motioncraft.generation.windows import plan_windows

    motion = pipe.generate(prompt, seconds=seconds, seed=seed, steps=steps, window=window, overlap=overlap)
    jumps = velocity_jumps(motion.data)
    starts = [w.start + w.known for w in plan_windows([(0, motion.num_frames)], window, overlap)[1:]]
    index = [s - 2 for s in starts if 2 <= s < len(jumps) + 2]
    return jumps[index], np.delete(jumps, index)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", type=Path, required=True, help="a stage-1 bundle (<run>/model)")
    parser.add_argument("--seconds", type=float, default=30.0, help="length of each motion (default 30)")
    parser.add_argument("--window", type=int, default=64, help="window frames (default 64, the speech branch's)")
    parser.add_argument("--overlap", type=int, default=16, help="known frames per window (default 16, generate's)")
    parser.add_argument("--steps", default="10,50", help="comma-separated sampling steps (default 10,50)")
    parser.add_argument("--seeds", default="0,1,2", help="comma-separated seeds (default 0,1,2)")
    parser.add_argument("--prompt", action="append", default=None, help="repeatable (default: three prompts)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    import motioncraft

    pipe = motioncraft.load(args.model, device="cpu")
    default_fade = pipe.seam_fade
    prompts = args.prompt or list(PROMPTS)
    seeds = [int(s) for s in args.seeds.split(",")]
    rows = []
    print(f"{platform.processor() or platform.machine()}, torch {torch.__version__}, {args.threads} thread(s)")
    print("| steps | seam fade | seams above interior p99 | seam median | interior median | largest seam / p99 |")
    print("|--:|--:|--:|--:|--:|--:|")
    for steps in [int(s) for s in args.steps.split(",")]:
        for fade in (0, default_fade):
            pipe.seam_fade = fade
            above = total = 0
            seam_all, inside_all, ratios = [], [], []
            for prompt in prompts:
                for seed in seeds:
                    seams, inside = seams_and_interior(
                        pipe, prompt, args.seconds, args.window, args.overlap, steps, seed
                    )
                    p99 = float(np.percentile(inside, 99))
                    above += int((seams > p99).sum())
                    total += len(seams)
                    seam_all.extend(seams.tolist())
                    inside_all.extend(inside.tolist())
                    ratios.append(float(seams.max()) / p99)
            row = {
                "steps": steps,
                "seam_fade": fade,
                "seams_above_p99": above,
                "seams": total,
                "seam_median": float(np.median(seam_all)),
                "interior_median": float(np.median(inside_all)),
                "largest_seam_over_p99_max": max(ratios),
                "largest_seam_over_p99_median": float(np.median(ratios)),
            }
            rows.append(row)
            print(
                f"| {steps} | {fade} | {above} of {total} | {row['seam_median']:.4f} | {row['interior_median']:.4f} "
                f"| {row['largest_seam_over_p99_median']:.2f} (worst {row['largest_seam_over_p99_max']:.2f}) |",
                flush=True,
            )
    if args.json is not None:
        args.json.write_text(json.dumps({"args": {k: str(v) for k, v in vars(args).items()}, "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
