"""``motioncraft export IN --out FILE [--format mc|amass|beat2|bvh|glb|gltf]``: convert a motion file for other tools.

``IN`` is any motion npz :meth:`Motion.load <motioncraft.motion.Motion.load>` reads (MotionCraft ``mc``,
AMASS SMPL-X, BEAT2). Without ``--format`` the output suffix decides (``.bvh`` -> bvh, ``.npz`` -> amass,
``.glb`` -> glb, ``.gltf`` -> gltf).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from motioncraft.cli.errors import PROG, run_guarded
from motioncraft.cli.parsing import ConfigErrorParser as _Parser
from motioncraft.errors import ConfigError

NAME = f"{PROG} export"


def build_parser() -> argparse.ArgumentParser:
    from motioncraft.export import BVH_UNITS, EXPORT_FORMATS, ROTATION_ORDERS

    formats = "\n".join(f"  {name:<6} {fmt.summary}" for name, fmt in EXPORT_FORMATS.items())
    parser = _Parser(
        prog=NAME,
        description=__doc__.splitlines()[0].split(": ", 1)[1],
        epilog=f"formats:\n{formats}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        allow_abbrev=False,
    )
    parser.add_argument("input", type=Path, metavar="IN", help="motion npz (mc, AMASS or BEAT2)")
    parser.add_argument("--out", type=Path, required=True, metavar="FILE", help="file to write")
    parser.add_argument("--format", dest="fmt", metavar="FORMAT", help=f"one of {', '.join(EXPORT_FORMATS)}")
    parser.add_argument("--overwrite", action="store_true", help="replace FILE if it exists")
    bvh = parser.add_argument_group("bvh options")
    bvh.add_argument("--unit", default="m", metavar="UNIT", help=f"length unit: {', '.join(BVH_UNITS)} (default m)")
    bvh.add_argument(
        "--rotation-order",
        default="ZXY",
        metavar="ORDER",
        help=f"Euler channel order: {', '.join(ROTATION_ORDERS)} (default ZXY)",
    )
    bvh.add_argument("--ground", action="store_true", help="shift vertically so the floor under the soles is y=0")
    gltf = parser.add_argument_group("glb/gltf options")
    gltf.add_argument("--mannequin", action="store_true", help="add the skinned wooden mannequin mesh to the skeleton")
    return parser


def main(argv: list[str]) -> int:
    """Run ``motioncraft export`` with ``argv`` (the arguments after ``export``)."""
    from motioncraft.export import export_format_for, export_motion
    from motioncraft.io import check_output_path
    from motioncraft.motion.motion import Motion

    args = build_parser().parse_args(argv)
    fmt = export_format_for(args.out, args.fmt)
    bvh_flags = args.unit != "m" or args.rotation_order != "ZXY" or args.ground
    if bvh_flags and fmt != "bvh":
        raise ConfigError(f"--unit, --rotation-order and --ground apply to bvh export only, not {fmt!r}")
    if args.mannequin and fmt not in ("glb", "gltf"):
        raise ConfigError(f"--mannequin applies to glb/gltf export only, not {fmt!r}")
    check_output_path(args.out, overwrite=args.overwrite)  # before loading: fail fast
    motion = Motion.load(args.input)
    options = {"unit": args.unit, "rotation_order": args.rotation_order, "ground": args.ground} if fmt == "bvh" else {}
    if args.mannequin:
        options["mannequin"] = True
    path = export_motion(motion, args.out, fmt, overwrite=args.overwrite, **options)
    print(f"wrote {path} ({fmt}, {motion.num_frames} frames at {motion.fps:g} fps)")
    return 0


if __name__ == "__main__":
    sys.exit(run_guarded(main, sys.argv[1:]))
