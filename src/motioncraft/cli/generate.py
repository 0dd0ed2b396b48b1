"""``motioncraft generate``: motion from text, a prompt timeline, speech and/or music, written to a folder.

Everything is written into a temporary sibling of ``--out`` and moved into place only when every
requested file exists, so a failure never leaves a half-written output folder.
"""

from __future__ import annotations

import argparse
import json
import platform
import re
import shutil
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

from motioncraft.cli.errors import PROG
from motioncraft.cli.parsing import CommandParser, parse_pairs
from motioncraft.errors import ConfigError, OutputExistsError

if TYPE_CHECKING:  # pragma: no cover
    from rich.progress import Progress

    from motioncraft.plugins.registry import Registry

#: output formats and the file each writes
FORMATS = {
    "npz": "SMPL-X npz (--npz-convention)",
    "bvh": "BVH with fingers",
    "glb": "glTF binary (skeleton; + mannequin mesh with --style mannequin)",
    "mp4": "skeleton video (+audio)",
    "gif": "animated GIF",
}


def build_parser() -> argparse.ArgumentParser:
    from motioncraft.diffusion.guidance import DEFAULT_GUIDANCE_FORM, GUIDANCE_FORMS
    from motioncraft.diffusion.samplers import DEFAULT_SAMPLER, DEFAULT_STEPS, SAMPLERS
    from motioncraft.motion.cleanup import CLEANUPS

    p = CommandParser(
        prog=f"{PROG} generate",
        description="Generate whole-body SMPL-X motion from text, speech and/or music with a trained model.",
        epilog="example: motioncraft generate --model runs/t2m-tiny-synth/model --branch runs/s2g-synth/branch "
        '--speech talk.wav --text "a person is giving a speech" --format npz,bvh,mp4 --out outputs/talk',
    )
    p.add_argument(
        "--model",
        required=True,
        help="model folder written by 'motioncraft fit' (…/model) or a Hugging Face Hub id org/name[@revision]",
    )
    p.add_argument(
        "--branch",
        action="append",
        default=[],
        help="control-branch folder (…/branch) or Hub id org/name[@revision]; repeatable",
    )
    p.add_argument("--text", action="append", default=None, help="caption; repeat with --at for a prompt timeline")
    p.add_argument("--at", default=None, help="start seconds of each --text, comma-separated (e.g. 0,4)")
    p.add_argument("--timeline", default=None, help="timeline file: lines 'SECONDS caption' or a YAML/JSON list")
    p.add_argument("--prompts", default=None, help="file with one prompt per line: generate them all in one batch")
    p.add_argument(
        "--speech", default=None, help="speech audio: wav, flac, ogg, mp3, m4a, webm, or a video's sound track"
    )
    p.add_argument(
        "--music", default=None, help="music audio: wav, flac, ogg, mp3, m4a, webm, or a video's sound track"
    )
    p.add_argument(
        "--cond",
        action="append",
        default=[],
        metavar="NAME=FILE",
        help="input of another installed modality plugin, e.g. --cond grip=force.npy; repeatable",
    )
    p.add_argument("--seconds", type=float, default=None, help="motion length (default: the audio's, or 6 s for text)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--steps",
        type=int,
        default=None,
        help=f"sampling steps (default: the model's: {DEFAULT_STEPS}, as the authors' DDIM, or what a distilled "
        "model records)",
    )
    p.add_argument(
        "--sampler",
        default=None,
        choices=list(SAMPLERS),
        help=f"ddim, ddpm (ancestral), dpmpp (DPM-Solver++ 2M: the same ODE in fewer steps) or consistency (a "
        f"distilled model's few-step sampler); default: the model's ({DEFAULT_SAMPLER}, or a distilled model's)",
    )
    p.add_argument("--guidance", default=None, help="per-condition weights, e.g. text=2.5,speech=2")
    p.add_argument(
        "--guidance-form",
        default=DEFAULT_GUIDANCE_FORM,
        choices=list(GUIDANCE_FORMS),
        help=f"how text and controls are guided together: nested = text, then text with each control; "
        f"independent = each against no condition (default {DEFAULT_GUIDANCE_FORM})",
    )
    p.add_argument("--scale", default=None, help="per-branch residual scales, e.g. speech=1.0,music=0.5")
    p.add_argument("--format", default="npz", help=f"comma-separated: {', '.join(FORMATS)} (default npz)")
    # the default is motioncraft.motion.smplx_io.DEFAULT_CONVENTION (not imported here: it would load torch)
    p.add_argument(
        "--npz-convention",
        default="amass",
        choices=["amass", "beat2", "mc"],
        help="npz layout: amass (Z up, no face; default), beat2 (Y up, with face) or mc (lossless)",
    )
    p.add_argument("--style", default="skeleton", choices=["skeleton", "mannequin"], help="video style (and glb mesh)")
    p.add_argument("--out", required=True, help="output folder (refused if it exists, unless --overwrite)")
    p.add_argument("--name", default="motion", help="file name stem (default 'motion')")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output folder")
    p.add_argument("--device", default=None, help="cpu, cuda, cuda:1, … (default: cuda if available)")
    p.add_argument(
        "--precision",
        default="fp32",
        choices=["fp32", "bf16"],
        help="bf16: bfloat16 autocast (faster on GPUs / CPUs with bf16 units; default fp32)",
    )
    p.add_argument(
        "--cleanup",
        action="append",
        default=None,
        choices=list(CLEANUPS),
        help="post-process the motion (repeatable; run in this order): smooth = low-pass every value at 6 Hz "
        "(removes frame-to-frame jitter), floor = move the whole body up or down so its soles stand on the floor, "
        "feet = remove foot sliding (toes pinned during contacts by leg IK)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    from motioncraft.cli.constraints import add_arguments

    add_arguments(p)
    return p


def parse_formats(value: str) -> list[str]:
    formats = [f.strip().lower() for f in value.split(",") if f.strip()]
    unknown = [f for f in formats if f not in FORMATS]
    if unknown or not formats:
        raise ConfigError(f"unknown --format {', '.join(unknown) or value!r}; choose from {', '.join(FORMATS)}")
    return list(dict.fromkeys(formats))


def main(argv: list[str], *, registry: Registry | None = None) -> int:
    """Run ``motioncraft generate``; ``registry`` is the command's plugin registry (default: discovered once here)."""
    args = build_parser().parse_args(argv)
    formats = parse_formats(args.format)
    guidance = parse_pairs(args.guidance, "--guidance")
    scales = parse_pairs(args.scale, "--scale")
    out = Path(args.out)
    if out.exists() and not args.overwrite:
        raise OutputExistsError("output folder already exists (pass --overwrite to replace it)", path=out)
    if args.prompts and (args.text or args.timeline or args.speech or args.music):
        raise ConfigError(
            "--prompts generates text-only motions; it cannot be combined with --text, --timeline or audio"
        )
    texts, at = _timeline(args)
    constraints = _constraints(args)
    if constraints and args.prompts:
        raise ConfigError("constraints apply to one motion; they cannot be combined with --prompts")
    extra = _conditions(args.cond)
    for source in (args.speech, args.music, *extra.values()):
        if source is not None and not Path(source).exists():
            from motioncraft.errors import InputFileError

            raise InputFileError("input file not found", path=source)

    import motioncraft
    from motioncraft.plugins.registry import Registry

    registry = Registry.discover() if registry is None else registry
    pipe = motioncraft.load(args.model, branches=args.branch, device=args.device, registry=registry)
    with _progress(not args.no_progress) as progress:
        if args.prompts:
            prompts = _read_prompts(args.prompts)
            motions = pipe.generate_batch(
                prompts,
                seconds=args.seconds or 6.0,
                seed=args.seed,
                steps=args.steps,
                sampler=args.sampler,
                guidance=guidance or None,
                guidance_form=args.guidance_form,
                precision=args.precision,
                progress=progress,
                cleanup=args.cleanup,
            )
            named = [(f"{i:03d}_{_slug(p)}", m) for i, (p, m) in enumerate(zip(prompts, motions, strict=True))]
        else:
            motion = pipe.generate(
                texts,
                speech=args.speech,
                music=args.music,
                conditions=extra,
                seconds=args.seconds,
                at=at,
                seed=args.seed,
                steps=args.steps,
                sampler=args.sampler,
                guidance=guidance or None,
                guidance_form=args.guidance_form,
                scales=scales or None,
                precision=args.precision,
                progress=progress,
                cleanup=args.cleanup,
                constraints=constraints or None,
            )
            named = [(args.name, motion)]

    audio = args.speech or args.music
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=_parent(out)))
    staging.chmod(0o755)
    try:
        for stem, motion in named:
            written = _write(motion, staging, stem, formats, args, audio)
            _sidecar(staging / f"{stem}.json", motion, args, argv, written, registry)
        _move_into_place(staging, out, overwrite=args.overwrite)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    print(f"wrote {len(named)} motion(s) to {out}")
    return 0


def _conditions(items: list[str]) -> dict[str, str]:
    out = {}
    for item in items:
        name, sep, path = item.partition("=")
        if not sep or not name.strip() or not path:
            raise ConfigError(f"--cond must look like NAME=FILE, got {item!r}")
        out[name.strip()] = path
    return out


def _timeline(args: argparse.Namespace) -> tuple[list[str] | None, list[float] | None]:
    from motioncraft.generation.timeline import parse_at, read_timeline

    if args.timeline:
        if args.text or args.at:
            raise ConfigError("give either --timeline or --text/--at, not both")
        return read_timeline(args.timeline)
    at = parse_at(args.at) if args.at else None
    if at is not None and not args.text:
        raise ConfigError("--at needs one --text per start time")
    return args.text, at


def _constraints(args: argparse.Namespace) -> list[Any]:
    from motioncraft.cli.constraints import check_entries, from_args

    extra = None
    if args.timeline and Path(args.timeline).suffix.lower() in {".json", ".yaml", ".yml"}:
        import yaml

        try:  # read_timeline already accepted the file
            data = yaml.safe_load(Path(args.timeline).read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, yaml.YAMLError):
            data = None
        if isinstance(data, dict) and "constraints" in data:
            extra = check_entries(data["constraints"], Path(args.timeline))
    return from_args(args, extra, Path(args.timeline) if extra else None)


def _read_prompts(path: str) -> list[str]:
    from motioncraft.errors import InputFileError
    from motioncraft.io.text import read_text_file

    lines = read_text_file(path, "prompts file").splitlines()
    prompts = [line.strip() for line in lines if line.strip() and not line.lstrip().startswith("#")]
    if not prompts:
        raise InputFileError("prompts file has no prompts", path=path)
    return prompts


def _write(
    motion: Any, folder: Path, stem: str, formats: list[str], args: argparse.Namespace, audio: str | None
) -> dict[str, str]:
    from motioncraft.export import export_motion
    from motioncraft.render import render_motion

    written = {}
    for fmt in formats:
        path = folder / f"{stem}.{fmt}"
        if fmt == "npz":
            export_motion(motion, path, args.npz_convention)
        elif fmt == "bvh":
            export_motion(motion, path, "bvh")
        elif fmt == "glb":
            export_motion(motion, path, "glb", mannequin=args.style == "mannequin")
        else:
            render_motion(motion, path, fmt=fmt, style=args.style, audio=audio if fmt == "mp4" else None)
        written[fmt] = path.name
    return written


def _sidecar(
    path: Path, motion: Any, args: argparse.Namespace, argv: list[str], written: dict[str, str], registry: Registry
) -> None:
    import torch

    from motioncraft import __version__
    from motioncraft.io.atomic import atomic_write_text
    from motioncraft.motion.cleanup import cleanup_names

    provenance = json.loads(str(motion.meta.get("generation", "{}")))
    record = {
        "motioncraft": __version__,
        "command": ["motioncraft", "generate", *argv],
        "frames": motion.num_frames,
        "fps": motion.fps,
        "seconds": motion.seconds,
        "seed": args.seed,
        "steps": int(motion.meta.get("steps", 0)),  # what ran: the model's default when --steps was not given
        "sampler": str(motion.meta.get("sampler", "")),
        "precision": args.precision,
        "guidance": parse_pairs(args.guidance, "--guidance"),
        "guidance_form": args.guidance_form,
        "scales": parse_pairs(args.scale, "--scale"),
        "cleanup": ",".join(cleanup_names(args.cleanup)) or None,  # what ran, in order
        "files": written,
        "inputs": provenance.get("conditions", {}),
        "timeline": provenance.get("timeline", []),
        "constraints": json.loads(str(motion.meta.get("constraints", "[]"))),
        "checkpoints": {
            "model": provenance.get("model"),
            "backbone_id": provenance.get("backbone_id"),
            "branches": provenance.get("branches", {}),
        },
        "versions": {
            "python": platform.python_version(),
            "torch": torch.__version__,
            "plugins": {r.name: f"{r.distribution} {r.version}" for r in registry.records if r.ok},
        },
    }
    atomic_write_text(path, json.dumps(record, indent=2, sort_keys=True) + "\n")


def _move_into_place(staging: Path, out: Path, *, overwrite: bool) -> None:
    from motioncraft.io.atomic import replace_dir

    if out.exists() and not overwrite:
        raise OutputExistsError("output folder appeared while generating; nothing was replaced", path=out)
    replace_dir(staging, out)


def _parent(out: Path) -> Path:
    parent = out.parent if str(out.parent) else Path(".")
    parent.mkdir(parents=True, exist_ok=True)
    return parent


def _slug(text: str, limit: int = 40) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")[:limit] or "prompt"


class _progress:
    """A rich progress bar over sampling steps (a no-op when disabled)."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self._bar: Progress | None = None

    def __enter__(self):
        if not self.enabled:
            return None
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

        bar = Progress(
            TextColumn("generating"),
            BarColumn(),
            TextColumn("{task.completed}/{task.total} steps"),
            TimeRemainingColumn(),
            transient=True,
        )
        self._bar = bar
        bar.__enter__()
        task = bar.add_task("generate", total=None)

        def update(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        return update

    def __exit__(self, *exc: Any) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)
