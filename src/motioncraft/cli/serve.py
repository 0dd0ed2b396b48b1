"""``motioncraft serve --model M [--branch B ...]``: a web page to generate motion and look at it in 3D.

The page (Gradio, the ``app`` extra) takes a prompt or a prompt timeline, audio for each loaded branch
(upload or microphone), seconds, seed, steps, guidance and branch scales, and shows the motion as an
interactive 3D view (orbit, play/pause, scrub), the MP4 with sound, and npz / BVH / glTF / motion.json
downloads. With a branch whose plugin can stream (speech), a Live tab follows the microphone: each second of
voice moves the 3D view. Requests queue on one worker sharing the model. Everything the page loads is served
by this process: it works with no network. Uploads and results live in the app's own temporary folder
(``--workdir``), removed at exit unless given.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

from motioncraft.cli.errors import PROG, run_guarded
from motioncraft.cli.parsing import ConfigErrorParser as _Parser
from motioncraft.errors import ConfigError

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.plugins.registry import Registry

NAME = f"{PROG} serve"


def _size(text: str) -> tuple[int, int]:
    width, sep, height = text.lower().partition("x")
    try:
        if not sep:
            raise ValueError
        return int(width), int(height)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels (e.g. 640x360), got {text!r}") from None


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog=NAME,
        description=__doc__.split("\n\n")[0].split(": ", 1)[1],
        allow_abbrev=False,
        epilog="example: motioncraft serve --model outputs/quickstart/runs/t2m/model "
        "[--branch DIR ...]   (then open http://127.0.0.1:7860)",
    )
    parser.add_argument(
        "--model", required=True, help="model folder (…/model) or Hugging Face Hub id org/name[@revision]"
    )
    parser.add_argument(
        "--branch", action="append", default=[], help="control-branch folder (…/branch) or Hub id; repeatable"
    )
    parser.add_argument(
        "--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1: this machine only)"
    )
    parser.add_argument("--port", type=int, default=7860, help="port (default 7860)")
    parser.add_argument("--device", default=None, help="cpu, cuda, cuda:1, … (default: cuda if available)")
    parser.add_argument("--max-queue", type=int, default=16, help="requests that may wait for the worker (default 16)")
    parser.add_argument(
        "--max-seconds", type=float, default=30.0, help="longest motion a request may ask for (default 30)"
    )
    parser.add_argument(
        "--max-steps", type=int, default=200, help="most sampling steps a request may ask for (default 200)"
    )
    parser.add_argument(
        "--steps",
        type=int,
        default=None,
        help="the page's default sampling steps (default: the model's: 50, or a distilled model's own; the Live "
        "tab: 10 per window, or a distilled model's own)",
    )
    parser.add_argument(
        "--video-size", type=_size, default=(640, 360), metavar="WxH", help="MP4 size (default 640x360)"
    )
    parser.add_argument(
        "--workdir",
        type=Path,
        default=None,
        help="the app's folder for uploads and results (default: a temporary folder removed at exit)",
    )
    return parser


def main(argv: list[str], *, registry: Registry | None = None) -> int:
    """Run ``motioncraft serve`` with ``argv``; ``registry``: the command's plugin registry (default: discovered once)."""
    args = build_parser().parse_args(argv)
    steps_ok = args.steps is None or 1 <= args.steps <= args.max_steps
    if args.max_queue < 1 or args.max_seconds <= 0 or args.max_steps < 1 or not steps_ok:
        raise ConfigError("--max-queue, --max-seconds and --max-steps must be positive and --steps <= --max-steps")
    workdir = args.workdir if args.workdir is not None else Path(tempfile.mkdtemp(prefix="motioncraft-serve-"))
    workdir.mkdir(parents=True, exist_ok=True)
    # Gradio keeps its uploads and served copies under GRADIO_TEMP_DIR: inside the app's own folder
    os.environ["GRADIO_TEMP_DIR"] = str((workdir / "gradio").resolve())
    os.environ.setdefault("GRADIO_ANALYTICS_ENABLED", "False")

    import motioncraft
    from motioncraft.app.page import build_page, launch
    from motioncraft.app.session import Studio
    from motioncraft.plugins.registry import Registry

    registry = Registry.discover() if registry is None else registry
    pipeline = motioncraft.load(args.model, branches=args.branch, device=args.device, registry=registry)
    studio = Studio(
        pipeline, root=workdir, max_seconds=args.max_seconds, video_size=args.video_size, max_steps=args.max_steps
    )
    try:
        from motioncraft.generation.streaming import stream_steps

        default_steps = args.steps if args.steps is not None else pipeline.sampling[1]
        live_steps = min(stream_steps(pipeline, steps=args.steps), args.max_steps)
        page = build_page(studio, max_queue=args.max_queue, default_steps=default_steps, live_steps=live_steps)
        print(f"serving {args.model} on http://{args.host}:{args.port} (Ctrl-C to stop)", flush=True)
        launch(page, studio, host=args.host, port=args.port, block=True)
    finally:
        if args.workdir is None:
            import shutil

            shutil.rmtree(workdir, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(run_guarded(main, sys.argv[1:]))
