"""Constraint figures of a trained model on the synthetic dataset's test split (benchmarks/RESULTS.md).

    python benchmarks/bench_constraints.py --model OUT/runs/t2m/model --speech-branch OUT/runs/s2g-synth/branch \\
        --data OUT/data/synth [--clips 10] [--frames 180] [--steps 20]

Every constraint is taken from a test clip's own motion, so each target is reachable; each clip is generated
``--frames`` long (two windows of the quick start's 120-frame model) from its own caption, seed 0:

1. **keyframes**: whole-body poses at frames 0, F/2 and F-1: joint error at the keyed frames; jerk at the seams
   (±2 frames around each keyed frame) vs the 99th percentile of the jerk elsewhere; foot skating;
2. **in-betweening**: the clip's first and last 20 frames; joint error on them and the seam jerk;
3. **part edit**: keep ``lower_body`` of the clip, regenerate the rest from another clip's caption: largest
   difference of a kept value to the source;
4. **root path**: the clip's x/z every 10 frames: path error with the constraint vs the same caption
   text-only (placed at the clip's first frame, facing its way, so only the path itself differs);
5. **joint target**: the right wrist where the clip has it at F/2, with the clip's first pose keyed so the
   body starts where the clip does: error with guidance vs the same without the target;
6. with ``--speech-branch``: each test speech clip's lower body kept, the upper body regenerated from the next
   clip's speech: upper-body Beat Alignment to that speech, edited vs the source.

The seam test of 1 and 2 is also applied, at the same frames, to each clip's source motion and to its text-only
generation, where nothing is constrained: how often a motion without seams passes it (its own pass rate).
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
    from motioncraft.evaluation import constraints as metrics
    from motioncraft.generation.constraints import Inbetween, JointTarget, KeepParts, Keyframes, RootPath
    from motioncraft.motion.layout import FPS, SLICES, parts_dims
    from motioncraft.motion.motion import Motion
    from motioncraft.motion.representation import heading, rotate_about_up, rotate_vectors_about_up
    from motioncraft.skeleton.fk import joint_positions
    from motioncraft.skeleton.kinematic_tree import JOINT_INDEX

    torch.set_num_threads(1)
    store = MotionStore.open(args.data)
    F = args.frames
    clips = [s for s in store.split("test") if s.meta.get("kind") == "text" and s.num_frames >= F][: args.clips]
    pipe = motioncraft.load(args.model, device=args.device)
    tx, tz = SLICES["trans"].start, SLICES["trans"].start + 2
    rows: dict[str, list[float]] = {}
    started = time.perf_counter()

    def add(key: str, value: float) -> None:
        rows.setdefault(key, []).append(value)

    def add_null(task: str, motion: torch.Tensor, seams: list[int], name: str) -> None:
        # the same statistic where no constraint is: does a motion without seams pass it?
        seam, interior = metrics.boundary_jerk(motion, seams)
        add(f"{task}_null_{name}", float(seam <= interior))

    def gen(caption: str, constraints: list, seconds: float | None = F / FPS) -> Motion:
        return pipe.generate(caption, seconds=seconds, steps=args.steps, seed=0, constraints=constraints or None)

    for n, clip in enumerate(clips):
        src = Motion(torch.tensor(store.motion(clip)[:F]).float())
        caption = clip.captions[0]
        # 1. keyframes
        keyed = [0, F // 2, F - 1]
        out = gen(caption, [Keyframes.from_motion(src, keyed)])
        add("kf_error", metrics.keyframe_error(out.data, src.data, keyed))
        add("kf_written_back", float(out.meta["constraints_written_back"]))
        mask = torch.zeros(F, dtype=torch.bool)
        mask[keyed] = True
        kf_seams = [s for s in metrics.boundaries(mask)] + [F // 2]
        seam, interior = metrics.boundary_jerk(out.data, kf_seams)
        add("kf_seam_jerk", seam)
        add("kf_interior_p99", interior)
        add_null("kf", src.data, kf_seams, "source")
        add("kf_skating", metrics.foot_skating_ratio(out.data))
        # 2. in-betweening
        k = 20
        out = gen(caption, [Inbetween(Motion(src.data[:k].clone()), Motion(src.data[-k:].clone()))])
        ends = [*range(k), *range(F - k, F)]
        add("ib_error", metrics.keyframe_error(out.data, src.data, ends))
        seam, interior = metrics.boundary_jerk(out.data, [k, F - k])
        add("ib_seam_jerk", seam)
        add("ib_interior_p99", interior)
        add_null("ib", src.data, [k, F - k], "source")
        add("ib_skating", metrics.foot_skating_ratio(out.data))
        # 3. part edit from another clip's caption
        other = clips[(n + 1) % len(clips)].captions[0]
        out = gen(other, [KeepParts(src, ("lower_body",))], seconds=None)
        kept = [d for d in parts_dims(["lower_body"]) if bool(out.present[d])]
        add("edit_kept_max", float((out.data[:, kept] - src.data[:, kept]).abs().max()))
        add("edit_skating", metrics.foot_skating_ratio(out.data))
        # 4. root path vs text-only
        frames = list(range(0, F, 10))
        points = src.data[frames][:, [tx, tz]]
        out = gen(caption, [RootPath(points, frames)])
        add("path_error", metrics.root_path_error(out.data, points, frames))
        add("path_skating", metrics.foot_skating_ratio(out.data))
        free = gen(caption, []).data.clone()
        yaw = heading(src.data[0, SLICES["root_orient"]]) - heading(free[0, SLICES["root_orient"]])
        shift = free[0, SLICES["trans"]].clone()
        shift[1] = 0.0
        free[:, SLICES["root_orient"]] = rotate_about_up(free[:, SLICES["root_orient"]], yaw)
        moved = rotate_vectors_about_up(free[:, SLICES["trans"]] - shift, yaw)
        moved[:, 0] += src.data[0, tx]
        moved[:, 2] += src.data[0, tz]
        free[:, SLICES["trans"]] = moved
        add("path_error_text_only", metrics.root_path_error(free, points, frames))
        add_null("kf", free, kf_seams, "free")
        add_null("ib", free, [k, F - k], "free")
        # 5. joint target
        f = F // 2
        wrist = JOINT_INDEX["right_wrist"]
        goal = joint_positions(src.data[f])[wrist].tolist()
        start = Keyframes.from_motion(src, [0])
        out = gen(caption, [start, JointTarget("right_wrist", f / FPS, goal)])
        add("joint_error", metrics.joint_target_error(out.data, [(f, wrist, goal)])[0])
        add("joint_skating", metrics.foot_skating_ratio(out.data))
        out = gen(caption, [start])
        add("joint_error_unguided", metrics.joint_target_error(out.data, [(f, wrist, goal)])[0])
        print(f"clip {n + 1}/{len(clips)} {clip.id} done ({time.perf_counter() - started:.0f} s)", flush=True)

    speech = _speech_edit(args, store, UPPER_JOINTS) if args.speech_branch else None
    _report(args, rows, speech, len(clips), time.perf_counter() - started)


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


def _report(args, rows, speech, clips, seconds) -> None:
    def mean(key: str) -> float:
        return statistics.fmean(rows[key])

    def worst(key: str) -> float:
        return max(rows[key])

    print()
    print(
        f"model {args.model}, {clips} test clips of {args.frames} frames, DDIM {args.steps} steps, seed 0, "
        f"{platform.processor() or platform.machine()}, {seconds:.0f} s"
    )
    print("| constraint | figure | mean | worst clip |")
    print("|---|---|---|---|")
    table = [
        ("keyframes (0, F/2, F-1)", "joint error at keyed frames (m)", "kf_error"),
        ("", "largest write-back of a fixed value (m or rad)", "kf_written_back"),
        ("", "seam jerk, max over ±2 frames (m/s³)", "kf_seam_jerk"),
        ("", "interior jerk, 99th percentile (m/s³)", "kf_interior_p99"),
        ("", "foot skating ratio", "kf_skating"),
        ("in-betweening (20 + 20 frames)", "joint error on the clips (m)", "ib_error"),
        ("", "seam jerk, max over ±2 frames (m/s³)", "ib_seam_jerk"),
        ("", "interior jerk, 99th percentile (m/s³)", "ib_interior_p99"),
        ("", "foot skating ratio", "ib_skating"),
        ("part edit (keep lower_body)", "largest kept-value difference", "edit_kept_max"),
        ("", "foot skating ratio", "edit_skating"),
        ("root path (every 10 frames)", "path error (m)", "path_error"),
        ("", "path error, text only (m)", "path_error_text_only"),
        ("", "foot skating ratio", "path_skating"),
        ("joint target (right wrist at F/2)", "joint error, guided (m)", "joint_error"),
        ("", "joint error, no target (m)", "joint_error_unguided"),
        ("", "foot skating ratio", "joint_skating"),
    ]
    for name, what, key in table:
        print(f"| {name} | {what} | {mean(key):.4g} | {worst(key):.4g} |")
    seams = sum(s <= i for s, i in zip(rows["kf_seam_jerk"], rows["kf_interior_p99"], strict=True))
    print(f"\nkeyframe seams at or below the interior p99: {seams}/{clips} clips")
    seams = sum(s <= i for s, i in zip(rows["ib_seam_jerk"], rows["ib_interior_p99"], strict=True))
    print(f"in-betweening seams at or below the interior p99: {seams}/{clips} clips")
    for task, label in (("kf", "keyframe"), ("ib", "in-betweening")):
        print(
            f"  the same {label} test where nothing is constrained (the statistic's own pass rate): "
            f"source clips {sum(rows[f'{task}_null_source']):.0f}/{clips}, "
            f"text-only generations {sum(rows[f'{task}_null_free']):.0f}/{clips}"
        )
    ratio = mean("path_error") / mean("path_error_text_only")
    print(f"path error / text-only: {ratio:.3g}")
    if speech:
        e, s = statistics.fmean(speech["edited"]), statistics.fmean(speech["source"])
        wins = sum(a > b for a, b in zip(speech["edited"], speech["source"], strict=True))
        print(
            f"speech edit (keep lower_body, new speech): upper-body Beat Alignment to the new speech "
            f"edited {e:.3f} vs source {s:.3f} ({wins}/{len(speech['edited'])} clips higher)"
        )


if __name__ == "__main__":
    main()
