"""The constraint benchmark of ``motioncraft eval --constraints``: every constraint kind on a dataset's own clips.

Each text clip of the split at least ``frames`` long is generated ``frames`` long from its own caption, and every
constraint is taken from the clip's own motion, so each target is reachable:

1. **keyframes**: whole-body poses at frames 0, F/2 and F-1. Reports the joint error at the keyed frames, the
   largest jerk within ±2 frames of the keys against the 99th percentile of the jerk elsewhere, and foot skating;
2. **in-betweening**: the clip's first and last 20 frames. Reports the joint error on them and the seam jerk;
3. **part edit**: keep ``lower_body``, regenerate the rest from the next clip's caption. Reports the largest
   difference of a kept value from the source;
4. **root path**: the clip's x/z every 10 frames. Reports the path error, against the same caption generated
   text-only and placed at the clip's first frame and heading;
5. **joint target**: the right wrist where the clip has it at F/2, with the first pose keyed. Reports the error
   with guidance against the same generation without the target.

The seam test is also applied, at the same frames, to the source motion and to the text-only generation, where
nothing is constrained. It compares a maximum of ≈ 25 samples with a p99 of the rest, so even motion without
seams fails it on some clips; that pass rate is the figure the constrained seams compare with.
"""

from __future__ import annotations

import statistics
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import torch

from motioncraft.errors import ConfigError
from motioncraft.evaluation import constraints as metrics

#: the frames each in-betweening clip gives at either end
INBETWEEN_FRAMES = 20
#: a root-path point every this many frames
PATH_EVERY = 10

#: (row name, figure, per-clip key) of the report, in order
FIGURES = (
    ("keyframes (0, F/2, F-1)", "joint error at keyed frames (m)", "kf_error"),
    ("", "largest write-back of a fixed value (m or rad)", "kf_written_back"),
    ("", "seam jerk, max over ±2 frames (m/s³)", "kf_seam_jerk"),
    ("", "interior jerk, 99th percentile (m/s³)", "kf_interior_p99"),
    ("", "foot skating ratio", "kf_skating"),
    (f"in-betweening ({INBETWEEN_FRAMES} + {INBETWEEN_FRAMES} frames)", "joint error on the clips (m)", "ib_error"),
    ("", "seam jerk, max over ±2 frames (m/s³)", "ib_seam_jerk"),
    ("", "interior jerk, 99th percentile (m/s³)", "ib_interior_p99"),
    ("", "foot skating ratio", "ib_skating"),
    ("part edit (keep lower_body)", "largest kept-value difference", "edit_kept_max"),
    ("", "foot skating ratio", "edit_skating"),
    (f"root path (every {PATH_EVERY} frames)", "path error (m)", "path_error"),
    ("", "path error, text only (m)", "path_error_text_only"),
    ("", "foot skating ratio", "path_skating"),
    ("joint target (right wrist at F/2)", "joint error, guided (m)", "joint_error"),
    ("", "joint error, no target (m)", "joint_error_unguided"),
    ("", "foot skating ratio", "joint_skating"),
)


@dataclass(frozen=True)
class ConstraintSuiteSettings:
    """What :func:`evaluate_constraints` generates: ``clips`` clips of ``frames`` frames, ``steps`` steps of
    ``sampler`` (None: the model's)."""

    split: str = "test"
    clips: int = 10
    frames: int = 180
    steps: int = 20
    seed: int = 0
    sampler: str | None = None


def evaluate_constraints(
    pipeline: Any,
    data_dir: str | Path,
    settings: ConstraintSuiteSettings = ConstraintSuiteSettings(),
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Run the suite with ``pipeline`` (a :class:`~motioncraft.generation.pipeline.MotionCraft`) on ``data_dir``'s
    split; returns ``{"settings", "clips", "per_clip", "summary"}`` (JSON-ready)."""
    from motioncraft.data.store.reader import MotionStore
    from motioncraft.generation.constraints import Inbetween, JointTarget, KeepParts, Keyframes, RootPath
    from motioncraft.motion.layout import FPS, SLICES, parts_dims
    from motioncraft.motion.motion import Motion
    from motioncraft.motion.representation import heading, rotate_about_up, rotate_vectors_about_up
    from motioncraft.skeleton.fk import joint_positions
    from motioncraft.skeleton.kinematic_tree import JOINT_INDEX

    store = MotionStore.open(data_dir)
    F = settings.frames
    if F < 2 * INBETWEEN_FRAMES + 2:
        raise ConfigError(f"constraints: --constraint-frames {F} is too short (at least {2 * INBETWEEN_FRAMES + 2})")
    clips = [
        s
        for s in store.split(settings.split)
        if s.captions and s.meta.get("kind", "text") == "text" and s.num_frames >= F
    ][: settings.clips]
    if len(clips) < 2:
        raise ConfigError(
            f"{data_dir}: {len(clips)} {settings.split} text clip(s) of at least {F} frames ({F / FPS:.1f} s); "
            "the constraint suite needs 2 (ask for fewer --constraint-frames)"
        )
    tx, tz = SLICES["trans"].start, SLICES["trans"].start + 2
    rows: dict[str, list[float]] = {}

    def add(key: str, value: float) -> None:
        rows.setdefault(key, []).append(float(value))

    def gen(caption: str, constraints: list, seconds: float | None = F / FPS) -> Motion:
        return pipeline.generate(
            caption,
            seconds=seconds,
            steps=settings.steps,
            sampler=settings.sampler,
            seed=settings.seed,
            constraints=constraints or None,
        )

    def seams(task: str, motion: torch.Tensor, where: list[int], name: str = "") -> None:
        seam, interior = metrics.boundary_jerk(motion, where)
        if name:  # the same test where nothing is constrained: does motion without seams pass it?
            add(f"{task}_null_{name}", float(seam <= interior))
        else:
            add(f"{task}_seam_jerk", seam)
            add(f"{task}_interior_p99", interior)

    k = INBETWEEN_FRAMES
    for n, clip in enumerate(clips):
        src = Motion(torch.tensor(store.motion(clip)[:F]).float())
        caption = clip.captions[0]
        # 1. keyframes
        keyed = [0, F // 2, F - 1]
        out = gen(caption, [Keyframes.from_motion(src, keyed)])
        add("kf_error", metrics.keyframe_error(out.data, src.data, keyed))
        add("kf_written_back", float(out.meta["constraints_written_back"]))  # 0: the sampler met the keys itself
        mask = torch.zeros(F, dtype=torch.bool)
        mask[keyed] = True
        kf_seams = [*metrics.boundaries(mask), F // 2]
        seams("kf", out.data, kf_seams)
        seams("kf", src.data, kf_seams, "source")
        add("kf_skating", metrics.foot_skating_ratio(out.data))
        # 2. in-betweening
        out = gen(caption, [Inbetween(Motion(src.data[:k].clone()), Motion(src.data[-k:].clone()))])
        add("ib_error", metrics.keyframe_error(out.data, src.data, [*range(k), *range(F - k, F)]))
        seams("ib", out.data, [k, F - k])
        seams("ib", src.data, [k, F - k], "source")
        add("ib_skating", metrics.foot_skating_ratio(out.data))
        # 3. part edit from the next clip's caption
        out = gen(clips[(n + 1) % len(clips)].captions[0], [KeepParts(src, ("lower_body",))], seconds=None)
        present = out.present
        assert present is not None  # generated motions always say which values they hold
        kept = [d for d in parts_dims(["lower_body"]) if bool(present[d])]
        add("edit_kept_max", float((out.data[:, kept] - src.data[:, kept]).abs().max()))
        add("edit_skating", metrics.foot_skating_ratio(out.data))
        # 4. root path against text-only, placed at the clip's first frame and heading
        frames = list(range(0, F, PATH_EVERY))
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
        seams("kf", free, kf_seams, "free")
        seams("ib", free, [k, F - k], "free")
        # 5. joint target, the body starting where the clip does
        f = F // 2
        wrist = JOINT_INDEX["right_wrist"]
        goal = joint_positions(src.data[f])[wrist].tolist()
        start = Keyframes.from_motion(src, [0])
        out = gen(caption, [start, JointTarget("right_wrist", f / FPS, goal)])
        add("joint_error", metrics.joint_target_error(out.data, [(f, wrist, goal)])[0])
        add("joint_skating", metrics.foot_skating_ratio(out.data))
        out = gen(caption, [start])
        add("joint_error_unguided", metrics.joint_target_error(out.data, [(f, wrist, goal)])[0])
        if progress is not None:
            progress(n + 1, len(clips))
    return {
        "format": "motioncraft-constraints",
        "settings": asdict(settings),
        "clips": [c.id for c in clips],
        "per_clip": rows,
        "summary": summarise(rows),
    }


def summarise(rows: dict[str, list[float]]) -> dict[str, Any]:
    """Mean and worst clip of every figure, the clips whose seams pass the test and its pass rate without seams."""
    out: dict[str, Any] = {key: {"mean": statistics.fmean(rows[key]), "worst": max(rows[key])} for _, _, key in FIGURES}
    clips = len(rows["kf_error"])
    for task in ("kf", "ib"):
        seam, p99 = rows[f"{task}_seam_jerk"], rows[f"{task}_interior_p99"]
        out[f"{task}_seams_passing"] = sum(s <= i for s, i in zip(seam, p99, strict=True))
        out[f"{task}_seams_passing_unconstrained"] = {
            "source": int(sum(rows[f"{task}_null_source"])),
            "text_only": int(sum(rows[f"{task}_null_free"])),
        }
    out["clips"] = clips
    out["path_error_ratio"] = out["path_error"]["mean"] / max(out["path_error_text_only"]["mean"], 1e-12)
    return out


def constraints_table(results: dict[str, Any]) -> str:
    """The suite's Markdown report: one table of every figure, then the seam and path lines."""
    s = results["summary"]
    cfg = results["settings"]
    clips = s["clips"]
    lines = [
        f"# Constraints: {clips} {cfg['split']} clips of {cfg['frames']} frames, {cfg['steps']} steps, seed {cfg['seed']}",
        "",
        "| constraint | figure | mean | worst clip |",
        "|---|---|--:|--:|",
    ]
    lines += [f"| {name} | {what} | {s[key]['mean']:.4g} | {s[key]['worst']:.4g} |" for name, what, key in FIGURES]
    lines.append("")
    for task, label in (("kf", "keyframe"), ("ib", "in-betweening")):
        free = s[f"{task}_seams_passing_unconstrained"]
        lines.append(
            f"- {label} seams at or below the interior p99: {s[f'{task}_seams_passing']}/{clips} clips "
            f"(where nothing is constrained: source motion {free['source']}/{clips}, "
            f"text-only generation {free['text_only']}/{clips})"
        )
    lines.append(f"- root path error / text-only: {s['path_error_ratio']:.3g}")
    return "\n".join(lines) + "\n"
