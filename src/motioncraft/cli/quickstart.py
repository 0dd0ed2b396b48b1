"""``motioncraft quickstart``: the whole pipeline on the bundled synthetic dataset, on a laptop CPU.

1. build the synthetic dataset, 2. train a small backbone (stage 1), 3. train the speech and the music
branches on it (stage 2), 4. generate from a prompt timeline (walk, then wave), a synthetic speech clip and a
synthetic music clip, each low-passed and stood on the floor (``--cleanup smooth --cleanup floor``), writing npz, bvh and mp4
(with sound) for each into ``OUT/results``. Steps that already finished are reused, so an interrupted quick start
resumes where it stopped.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from motioncraft.cli.errors import PROG
from motioncraft.cli.parsing import CommandParser

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.plugins.registry import Registry

#: The text example: a prompt timeline of (caption, start second) over :data:`TEXT_SECONDS`, walking and then waving.
#: The one caption "a person walks forward and waves with the right hand" makes the quick start's 400-step model
#: glide with its legs still: it has not learnt to order two actions named in one sentence (benchmarks/RESULTS.md,
#: "The walker's legs: one caption for two actions").
TEXT_TIMELINE: tuple[tuple[str, float], ...] = (
    ("a person walks forward", 0.0),
    ("a person waves with the right hand", 3.5),
)
TEXT_SECONDS = 6.0
#: The cleanups every example gets: the small model shakes the body from frame to frame and sinks it 1-8 cm into
#: the floor (benchmarks/RESULTS.md, "Jitter filtered out" and "Feet under the floor").
CLEANUP = ("smooth", "floor")


def build_parser() -> argparse.ArgumentParser:
    p = CommandParser(prog=f"{PROG} quickstart", description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--out", default="outputs/quickstart", help="folder for data, runs and results (default %(default)s)"
    )
    p.add_argument("--t2m-steps", type=int, default=400, help="stage-1 training steps (default %(default)s)")
    p.add_argument(
        "--branch-steps", type=int, default=100, help="training steps per control branch (default %(default)s)"
    )
    p.add_argument("--steps", type=int, default=50, help="sampling steps when generating (default %(default)s)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--text",
        action="append",
        default=None,
        help="caption of the text example; repeat with --at for a timeline (default: "
        + ", then ".join(f"{t!r} from {at:g} s" for t, at in TEXT_TIMELINE)
        + f", {TEXT_SECONDS:g} s in all)",
    )
    p.add_argument("--at", default=None, help="start seconds of each --text, comma-separated (e.g. 0,3.5)")
    p.add_argument("--retrain", action="store_true", help="train again even when a finished model exists")
    return p


def main(argv: list[str], *, registry: Registry | None = None) -> int:
    """Run ``motioncraft quickstart``; its training and generation steps share ``registry`` (default: discovered)."""
    args = build_parser().parse_args(argv)
    text_args = _text_example(args.text, args.at)  # a bad timeline fails before anything is trained
    from rich.console import Console

    from motioncraft.plugins.registry import Registry

    registry = Registry.discover() if registry is None else registry

    console = Console(stderr=True)
    out = Path(args.out)
    started = time.perf_counter()
    data = out / "data" / "synth"
    runs = out / "runs"

    def stage(title: str) -> None:
        console.rule(f"[bold]{title}[/bold]  [dim]({time.perf_counter() - started:.0f} s)[/dim]")

    stage("1/4 synthetic dataset")
    from motioncraft.data.store import is_dataset_dir

    if is_dataset_dir(data):
        console.print(f"reusing {data}")
    else:
        from motioncraft.data.synth import build_synth

        build_synth(data, seed=args.seed, progress=True)

    from motioncraft.cli.train import run

    common = [f"data.data_dir={data}", f"seed_everything={args.seed}"]
    model = runs / "t2m" / "model"
    stage("2/4 backbone (text-to-motion)")
    if (model / "config.json").is_file() and not args.retrain:
        console.print(f"reusing {model}")
    else:
        run(
            "fit",
            [
                "--recipe",
                "t2m/quickstart-synth",
                *common,
                f"trainer.default_root_dir={runs / 't2m'}",
                f"trainer.max_steps={args.t2m_steps}",
                f"trainer.val_check_interval={max(1, args.t2m_steps // 2)}",
            ],
            registry=registry,
        )

    branches = {}
    for name, recipe in (("speech", "s2g-synth"), ("music", "m2d-synth")):
        stage(f"3/4 {name} branch")
        folder = runs / recipe / "branch"
        branches[name] = folder
        if (folder / "branch.json").is_file() and not args.retrain:
            console.print(f"reusing {folder}")
            continue
        run(
            "fit",
            [
                "--recipe",
                recipe,
                *common,
                f"model.backbone={model}",
                "data.batch_size=16",
                f"trainer.default_root_dir={runs / recipe}",
                f"trainer.max_steps={args.branch_steps}",
                f"trainer.val_check_interval={max(1, args.branch_steps // 2)}",
            ],
            registry=registry,
        )

    stage("4/4 generate")
    results = out / "results"
    speech_clip, music_clip = _test_clips(data)
    from motioncraft.cli.generate import main as generate

    base = [
        "--model",
        str(model),
        "--steps",
        str(args.steps),
        "--seed",
        str(args.seed),
        "--format",
        "npz,bvh,mp4",
        *(a for name in CLEANUP for a in ("--cleanup", name)),
        "--overwrite",
        "--out",
    ]
    generate([*base, str(results / "text"), *text_args, "--seconds", f"{TEXT_SECONDS:g}"], registry=registry)
    generate(
        [
            *base,
            str(results / "speech"),
            "--branch",
            str(branches["speech"]),
            "--speech",
            str(speech_clip),
            "--text",
            "a person is giving a speech",
        ],
        registry=registry,
    )
    generate(
        [*base, str(results / "music"), "--branch", str(branches["music"]), "--music", str(music_clip)],
        registry=registry,
    )
    console.rule(f"done in {time.perf_counter() - started:.0f} s")
    print(f"results: {results.resolve()}")
    return 0


def _text_example(texts: list[str] | None, at: str | None) -> list[str]:
    """The ``motioncraft generate`` arguments of the text example (``--text … [--at …]``), checked as a timeline."""
    from motioncraft.errors import ConfigError
    from motioncraft.generation.timeline import build_timeline, frame_spans, parse_at
    from motioncraft.layout import FPS

    starts: list[float] | None
    if texts is None:
        if at is not None:
            raise ConfigError("--at needs one --text per start time")
        texts, starts = [t for t, _ in TEXT_TIMELINE], [s for _, s in TEXT_TIMELINE]
    else:
        starts = parse_at(at) if at is not None else None  # None: the prompts share the time evenly
    frame_spans(build_timeline(list(texts), starts, TEXT_SECONDS), round(TEXT_SECONDS * FPS), FPS)
    out = [a for t in texts for a in ("--text", t)]
    if starts is not None:
        out += ["--at", ",".join(f"{s:g}" for s in starts)]
    return out


def first_test_recordings(store: Any) -> dict[str, Path]:
    """Modality -> the first test-split recording of a :class:`~motioncraft.data.store.MotionStore` with it."""
    found: dict[str, Path] = {}
    for i, seq in enumerate(store):
        path = store.audio_path(i)
        if seq.split == "test" and path is not None:
            for modality in seq.features:
                found.setdefault(modality, path)
    return found


def _test_clips(data: Path) -> tuple[Path, Path]:
    """The first test-split speech and music recordings of the synthetic dataset."""
    from motioncraft.data.store import MotionStore
    from motioncraft.errors import InputFileError

    found = first_test_recordings(MotionStore.open(data))
    missing = [m for m in ("speech", "music") if m not in found]
    if missing:
        raise InputFileError(f"the dataset has no test-split {' or '.join(missing)} audio", path=data)
    return found["speech"], found["music"]
