"""Trajectory control branch: does the body follow a requested root path, with the branch and without it?

    PYTHONPATH=plugins/motioncraft-trajectory/src python benchmarks/bench_trajectory.py \\
        --model OUT/runs/t2m/model --branch OUT/runs/trajectory-synth/branch --data OUT/data/synth \\
        [--clips 8] [--min-travel 1.0] [--weights 1,2.5,5] [--steps 50] [--caption TEXT]

The requested path is each test clip's own root path (``motioncraft_trajectory.path.motion_path``: x, z, heading
a frame) over its first window (at most the backbone's ``max_frames``, so one window and its canonical frame,
exact); the first ``--clips`` test text clips travelling at least ``--min-travel`` metres are used. Each is
generated from its caption (seed 0, DDIM ``--steps``) with text only, and with text + the path branch at each
guidance weight of the path in ``--weights``. ``--caption TEXT`` replaces every clip's caption by ``TEXT`` (a prompt
that does not travel, e.g. "a person waves with the right hand", so that the branch alone has to make the body
go; ``--caption ""``: no text at all). Per row, means over clips:

* **path error** (m): mean ground-plane distance between the generated and the requested root path, both in the
  clip's starting frame (the plugin's ``path_error`` metric);
* **end error** (m): the same at the last frame;
* **travel ratio**: distance from the first to the last frame's root, generated over requested (1 = as far).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from motioncraft.data.store.reader import MotionStore
from motioncraft.generation.conditions import Condition
from motioncraft.motion.layout import FPS
from motioncraft.plugins.registry import Registry
from motioncraft_trajectory.path import motion_path, window_frame
from motioncraft_trajectory.spec import NAME, SPEC


def _local(path) -> torch.Tensor:
    return window_frame(torch.as_tensor(path).double()[None])[0, :, :2]


def score(requested: torch.Tensor, motion_data: torch.Tensor) -> dict[str, float]:
    """Path error, end error and travel ratio of one generated motion against the requested local path."""
    generated = _local(motion_path(motion_data))
    n = min(len(generated), len(requested))
    gap = torch.linalg.vector_norm(generated[:n] - requested[:n], dim=-1)
    wanted = float(torch.linalg.vector_norm(requested[n - 1] - requested[0]))
    went = float(torch.linalg.vector_norm(generated[n - 1] - generated[0]))
    return {"path_error": float(gap.mean()), "end_error": float(gap[-1]), "travel_ratio": went / max(wanted, 1e-6)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", type=Path, required=True, help="stage-1 model folder")
    parser.add_argument("--branch", type=Path, required=True, help="trajectory branch folder")
    parser.add_argument("--data", type=Path, required=True, help="dataset folder (its test split's text clips)")
    parser.add_argument("--clips", type=int, default=8)
    parser.add_argument("--min-travel", type=float, default=1.0, help="metres a clip's window must travel")
    parser.add_argument("--weights", default="1,2.5,5", help="guidance weights of the path to try")
    parser.add_argument("--scales", default="1", help="residual scales of the branch to try")
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--caption", default=None, help='one caption for every clip instead of its own ("": no text)')
    args = parser.parse_args()

    import motioncraft

    registry = Registry.from_specs([SPEC])
    pipe = motioncraft.load(args.model, branches=[args.branch], device="cpu", registry=registry)
    store = MotionStore.open(args.data)
    chosen = []
    for seq in store.split("test"):
        if seq.meta.get("kind") != "text":
            continue
        motion = torch.from_numpy(store.motion(seq)[: pipe.max_frames].copy()).float()
        path = motion_path(motion)
        if float(torch.linalg.vector_norm(_local(path)[-1])) >= args.min_travel:
            chosen.append((seq, motion, path))
        if len(chosen) == args.clips:
            break
    rows: dict[str, list[dict[str, float]]] = {}
    for seq, motion, path in chosen:
        requested = _local(path)
        seconds = motion.shape[0] / FPS
        common = {"seconds": seconds, "seed": 0, "steps": args.steps}
        caption = seq.captions[0] if args.caption is None else (args.caption or None)
        text_only = pipe.generate(caption, **common)
        rows.setdefault("text only", []).append(score(requested, text_only.data))
        condition = Condition.from_features(NAME, path, SPEC.feature_rate)
        for scale in [float(s) for s in args.scales.split(",")]:
            for weight in [float(w) for w in args.weights.split(",")]:
                out = pipe.generate(
                    caption,
                    conditions={NAME: condition},
                    guidance={NAME: weight},
                    scales={NAME: scale},
                    **common,
                )
                rows.setdefault(f"text + path (w={weight:g}, scale={scale:g})", []).append(score(requested, out.data))
    wanted = [float(torch.linalg.vector_norm(_local(p)[-1])) for _, _, p in chosen]
    captions = (
        "their own captions" if args.caption is None else f"caption {args.caption!r}" if args.caption else "no text"
    )
    print(
        f"{len(chosen)} test clips ({captions}), requested travel {sum(wanted) / max(len(wanted), 1):.2f} m on average"
    )
    print("| row | path error (m) | end error (m) | travel ratio |")
    print("|---|---|---|---|")
    summary = {}
    for name, scores in rows.items():
        mean = {k: sum(s[k] for s in scores) / len(scores) for k in scores[0]}
        summary[name] = mean
        print(f"| {name} | {mean['path_error']:.3f} | {mean['end_error']:.3f} | {mean['travel_ratio']:.2f} |")
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
