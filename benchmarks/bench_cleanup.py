"""Foot-contact cleanup (``cleanup="feet"``): skating before and after, and how much else of the pose moves.

    python benchmarks/bench_cleanup.py --data OUT/data/synth [--model OUT/runs/t2m/model --generate 8]
        [--results OUT/results] [--max-clips N]

Rows: the test split's text clips as recorded (ground truth), each quick-start ``motion.npz`` under ``--results``
(``text``, ``speech``, ``music``), and with ``--model`` the model's motions for the first ``--generate`` test
captions (each as long as its clip, at most 6 s; DDIM 50 steps, seed 0). Per row, over all its clips:

* **skating** before and after: GMD's foot-skating ratio, the ``foot_skating`` of ``motioncraft eval``
  (:func:`motioncraft.evaluation.metrics.sanity.foot_skating`, floor y = 0 at sole level), frame pairs pooled;
* **contact**: the fraction of frames in which the cleanup pins a toe;
* **pose change** (cm): world displacement of the non-leg joints (max: the cleanup leaves them alone), and of the
  leg joints (hip, knee, ankle, toe) in frames outside the contact spans (mean, max) and inside them (mean).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from motioncraft.data.store.reader import MotionStore
from motioncraft.evaluation.metrics.sanity import foot_skating, sole_heights
from motioncraft.motion.cleanup import LEG_JOINTS, cleanup_feet_data
from motioncraft.motion.motion import Motion
from motioncraft.skeleton.fk import joint_positions

_CM = 100.0
_OTHER = [j for j in range(55) if j not in LEG_JOINTS]
_LEGS = list(LEG_JOINTS)


def _skating(data: torch.Tensor) -> tuple[int, int]:
    motion = data.double()[None]
    joints = joint_positions(motion)
    skating, valid = foot_skating(joints, sole_heights(motion, joints))
    return int(skating.sum()), int(valid.sum())


def score(name: str, clips: list[torch.Tensor]) -> dict[str, float | int | str]:
    """The row's figures (see the module docstring) for raw ``(F, 322)`` clips."""
    before = after = pairs = frames = pinned = 0
    other_max = out_max = 0.0
    out_sum = out_n = in_sum = in_n = 0.0
    for data in clips:
        cleaned, contacts = cleanup_feet_data(data)
        s0, n = _skating(data)
        s1, _ = _skating(cleaned)
        before, after, pairs = before + s0, after + s1, pairs + n
        move = torch.linalg.vector_norm(joint_positions(cleaned.double()) - joint_positions(data.double()), dim=-1)
        held = contacts.any(-1)
        frames, pinned = frames + data.shape[0], pinned + int(held.sum())
        other_max = max(other_max, float(move[:, _OTHER].max()))
        legs = move[:, _LEGS]
        if (~held).any():
            out_max = max(out_max, float(legs[~held].max()))
            out_sum, out_n = out_sum + float(legs[~held].sum()), out_n + legs[~held].numel()
        in_sum, in_n = in_sum + float(legs[held].sum()), in_n + legs[held].numel()
    return {
        "row": name,
        "clips": len(clips),
        "frames": frames,
        "skating_before": before / max(pairs, 1),
        "skating_after": after / max(pairs, 1),
        "contact": pinned / max(frames, 1),
        "other_max_cm": other_max * _CM,
        "legs_out_mean_cm": out_sum / max(out_n, 1) * _CM,
        "legs_out_max_cm": out_max * _CM,
        "legs_in_mean_cm": in_sum / max(in_n, 1) * _CM,
    }


def _generated(model: Path, captions: list[str], seconds: list[float]) -> list[torch.Tensor]:
    import motioncraft

    pipeline = motioncraft.load(model, device="cpu")
    motions = pipeline.generate_batch(captions, seconds=seconds, seed=0, steps=50)
    return [m.data for m in motions]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, required=True, help="dataset folder (its test split's text clips)")
    parser.add_argument("--results", type=Path, default=None, help="quick-start results folder (*/motion.npz)")
    parser.add_argument("--model", type=Path, default=None, help="stage-1 model folder to generate with")
    parser.add_argument("--generate", type=int, default=8, help="test captions to generate for (with --model)")
    parser.add_argument("--max-clips", type=int, default=None, help="at most this many ground-truth clips")
    args = parser.parse_args()

    store = MotionStore.open(args.data)
    tests = [s for s in store.split("test") if s.meta.get("kind") == "text"][: args.max_clips]
    rows = [score("ground truth (test, text)", [torch.from_numpy(store.motion(s).copy()).float() for s in tests])]
    if args.results is not None:
        for path in sorted(args.results.glob("*/motion.npz")):
            rows.append(score(f"quick start {path.parent.name}", [Motion.load(path).data]))
    if args.model is not None:
        chosen = tests[: args.generate]
        seconds = [min(6.0, s.seconds) for s in chosen]
        clips = _generated(args.model, [s.captions[0] for s in chosen], seconds)
        rows.append(score(f"generated ({len(clips)} test captions)", clips))

    header = ("row", "clips", "frames", "skating_before", "skating_after", "contact", "other_max_cm")
    header += ("legs_out_mean_cm", "legs_out_max_cm", "legs_in_mean_cm")
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for row in rows:
        cells = [f"{row[k]:.4f}" if isinstance(row[k], float) else str(row[k]) for k in header]
        print("| " + " | ".join(cells) + " |")
    print(json.dumps(rows))


if __name__ == "__main__":
    main()
