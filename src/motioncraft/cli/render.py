"""``motioncraft render IN --out FILE.mp4|.gif``: a preview video of a motion, with sound if given.

``IN`` is any motion npz :meth:`Motion.load <motioncraft.motion.Motion.load>` reads. Styles: ``skeleton``
(bones, fast) and ``mannequin`` (the skinned wooden mannequin, slower). Views are panels side by side.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from motioncraft.cli.errors import PROG, run_guarded
from motioncraft.cli.parsing import ConfigErrorParser as _Parser

NAME = f"{PROG} render"


def _size(text: str) -> tuple[int, int]:
    width, sep, height = text.lower().partition("x")
    try:
        if not sep:
            raise ValueError
        return int(width), int(height)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels (e.g. 854x480), got {text!r}") from None


def _views(text: str) -> tuple[str, ...]:
    return tuple(v.strip() for v in text.split(",") if v.strip())


def build_parser() -> argparse.ArgumentParser:
    from motioncraft.render import DEFAULT_SIZE, RENDER_STYLES, VIEWS

    parser = _Parser(prog=NAME, description=__doc__.splitlines()[0].split(": ", 1)[1], allow_abbrev=False)
    parser.add_argument("input", type=Path, metavar="IN", help="motion npz (mc, AMASS or BEAT2)")
    parser.add_argument("--out", type=Path, required=True, metavar="FILE", help="output .mp4 or .gif")
    parser.add_argument("--audio", type=Path, metavar="FILE", help="sound to mux into the MP4 (wav, flac, ogg, mp3)")
    parser.add_argument("--style", default="skeleton", metavar="STYLE", help=f"{' or '.join(RENDER_STYLES)}")
    parser.add_argument(
        "--views",
        type=_views,
        default=("front", "side"),
        metavar="V1,V2",
        help=f"comma-separated panels from {', '.join(VIEWS)} (default front,side)",
    )
    parser.add_argument("--fps", type=float, metavar="N", help="output frame rate (default: the motion's; GIF <= 25)")
    parser.add_argument(
        "--size",
        type=_size,
        default=DEFAULT_SIZE,
        metavar="WxH",
        help=f"frame size in pixels (default {DEFAULT_SIZE[0]}x{DEFAULT_SIZE[1]})",
    )
    parser.add_argument("--title", help="text drawn at the top (default: the input file name)")
    parser.add_argument("--overwrite", action="store_true", help="replace FILE if it exists")
    parser.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="show a progress bar (default: when stderr is a terminal)",
    )
    return parser


def main(argv: list[str]) -> int:
    """Run ``motioncraft render`` with ``argv`` (the arguments after ``render``)."""
    from motioncraft.io import check_output_path
    from motioncraft.motion.motion import Motion
    from motioncraft.render import render_motion

    args = build_parser().parse_args(argv)
    check_output_path(args.out, overwrite=args.overwrite)  # before loading: fail fast
    motion = Motion.load(args.input)
    progress = sys.stderr.isatty() if args.progress is None else args.progress
    path = render_motion(
        motion,
        args.out,
        views=args.views,
        style=args.style,
        audio=args.audio,
        fps=args.fps,
        size=args.size,
        title=args.input.name if args.title is None else args.title,
        progress=progress,
        overwrite=args.overwrite,
    )
    print(f"wrote {path} ({motion.seconds:.2f} s, {args.style}, {'+'.join(args.views)})")
    return 0


if __name__ == "__main__":
    sys.exit(run_guarded(main, sys.argv[1:]))
