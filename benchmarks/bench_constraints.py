"""Constraint figures of a trained model on the synthetic dataset's test split (benchmarks/RESULTS.md).

    python benchmarks/bench_constraints.py --model OUT/runs/t2m/model --speech-branch OUT/runs/s2g-synth/branch \\
        --data OUT/data/synth [--clips 10] [--frames 180] [--steps 20]

Runs ``motioncraft eval --constraints`` (:mod:`motioncraft.evaluation.constraint_suite`: keyframes, in-betweening,
part edit, root path, joint target, each taken from a test clip's own motion; their errors, seam jerk against the
interior and the seam test's pass rate where nothing is constrained, foot skating), and with ``--speech-branch``
one more figure: each test speech clip's lower body kept and the upper body regenerated from the next clip's
speech, its upper-body Beat Alignment to that speech against the source's.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import torch

UPPER_JOINTS = (9, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21)  # spine3, neck, collars, head, shoulders..wrists


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--model", required=True)
    p.add_argument("--data", required=True)
    p.add_argument("--speech-branch", default=None)
    p.add_argument("--clips", type=int, default=10)
    p.add_argument("--frames", type=int, default=180)
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--device", default="cpu")
    args = p.parse_args()

    import motioncraft
    from motioncraft.data.store.reader import MotionStore
    from motioncraft.evaluation.constraint_suite import ConstraintSuiteSettings, constraints_table, evaluate_constraints

    torch.set_num_threads(1)
    started = time.perf_counter()
    pipe = motioncraft.load(args.model, device=args.device)
    settings = ConstraintSuiteSettings(clips=args.clips, frames=args.frames, steps=args.steps)
    results = evaluate_constraints(
        pipe, args.data, settings, progress=lambda n, total: print(f"clip {n}/{total} done", flush=True)
    )
    speech = _speech_edit(args, MotionStore.open(args.data), UPPER_JOINTS) if args.speech_branch else None
    print()
    print(f"model {args.model}, {platform.processor() or platform.machine()}, {time.perf_counter() - started:.0f} s")
    print(constraints_table(results))
    if speech:
        e, s = statistics.fmean(speech["edited"]), statistics.fmean(speech["source"])
        wins = sum(a > b for a, b in zip(speech["edited"], speech["source"], strict=True))
        print(
            f"speech edit (keep lower_body, new speech): upper-body Beat Alignment to the new speech "
            f"edited {e:.3f} vs source {s:.3f} ({wins}/{len(speech['edited'])} clips higher)"
        )


def _speech_edit(args, store, upper) -> dict[str, list[float]]:
    import motioncraft
    from motioncraft.evaluation.metrics.beat_alignment import beat_alignment_scores, beats_from_times
    from motioncraft.generation.conditions import load_condition
    from motioncraft.generation.constraints import KeepParts
    from motioncraft.motion.motion import Motion
    from motioncraft.skeleton.fk import joint_positions

    pipe = motioncraft.load(args.model, branches=[args.speech_branch], device=args.device)
    reader = pipe.registry.get("speech").load_beat_reader()
    clips = [s for s in store.split("test") if s.meta.get("kind") == "speech"]
    out: dict[str, list[float]] = {"edited": [], "source": []}
    for n, clip in enumerate(clips):
        target = clips[(n + 1) % len(clips)]
        audio = str(store.audio_path(target))
        frames = min(clip.num_frames, target.num_frames)
        src = Motion(torch.tensor(store.motion(clip)[:frames]).float())
        cond = load_condition("speech", audio, registry=pipe.registry)
        beats = beats_from_times([list(reader(cond.features.numpy(), cond.rate))], frames)
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the audio is cropped to the source's length
            edited = pipe.generate(
                "a person is giving a speech",
                speech=audio,
                seconds=frames / 30.0,
                steps=args.steps,
                seed=0,
                constraints=[KeepParts(src, ("lower_body",))],
            )
        for key, motion in (("edited", edited.data), ("source", src.data)):
            pos = joint_positions(motion.double())[None][:, :, list(upper)]
            score, _ = beat_alignment_scores(pos, beats)
            out[key].append(float(score[0]))
    return out


if __name__ == "__main__":
    main()
