"""``motioncraft generate``'s constraint flags and constraint files -> :mod:`motioncraft.generation.constraints`.

``--keyframes FILE[@FRAMES]``, ``--inbetween START END``, ``--edit MOTION --keep PARTS``, ``--path CSV``,
``--joint NAME@SECONDS=X,Y,Z`` and ``--constraints FILE`` (a YAML/JSON list of the same, see README "Edit and
constrain"); a YAML/JSON timeline file may carry a ``constraints:`` list too.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from motioncraft.errors import ConfigError, InputFileError
from motioncraft.io.text import parse_json_or_yaml, read_text_file

#: ``--constraints`` entry types and the keys each takes
ENTRY_KEYS = {
    "keyframes": {"motion", "frames", "at", "parts"},
    "inbetween": {"start", "end"},
    "edit": {"motion", "keep"},
    "path": {"file", "points"},
    "joint": {"joint", "seconds", "position"},
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The constraint flags of ``motioncraft generate``."""
    g = p.add_argument_group("edit and constrain (see README 'Edit and constrain')")
    g.add_argument(
        "--keyframes",
        action="append",
        default=[],
        metavar="FILE[@FRAMES]",
        help="keyframes from a motion file: its frames FRAMES (comma-separated, default all) at the same frames "
        "of the output, or SRC:DST pairs to place them elsewhere (pose.npz@0:90 puts its frame 0 at frame 90); "
        "repeatable",
    )
    g.add_argument(
        "--inbetween",
        nargs=2,
        default=None,
        metavar=("START", "END"),
        help="start with motion file START and end with motion file END; the model generates the frames between",
    )
    g.add_argument("--edit", default=None, metavar="MOTION", help="motion file to edit (keep --keep parts of it)")
    g.add_argument(
        "--keep",
        action="append",
        default=[],
        metavar="PARTS",
        help="body parts of --edit to keep, comma-separated: part tokens (head, spine, left_arm, right_arm, left_leg, "
        "right_leg, root, trans, face, left_hand, right_hand) or groups (lower_body, upper_body, legs, arms, hands, "
        "trajectory, body)",
    )
    g.add_argument(
        "--path",
        default=None,
        metavar="CSV",
        help="root path: rows 'seconds,x,z' or 'seconds,x,z,heading' (metres, "
        "radians about +Y from +Z); a header line is allowed",
    )
    g.add_argument(
        "--joint",
        action="append",
        default=[],
        metavar="NAME@SECONDS=X,Y,Z",
        help="world-space joint target (metres, Y up), e.g. right_wrist@2.0=0.3,1.1,0.4; repeatable",
    )
    g.add_argument("--constraints", default=None, metavar="FILE", help="YAML/JSON list of constraints (see README)")


def from_args(
    args: argparse.Namespace, extra: list[dict[str, Any]] | None = None, extra_file: Path | None = None
) -> list[Any]:
    """Constraint objects for the parsed flags, plus ``extra`` entries (from timeline file ``extra_file``).

    Relative file names in a file's entries are relative to that file.
    """
    from motioncraft.generation.constraints import Inbetween, JointTarget, KeepParts

    out: list[Any] = []
    for spec in args.keyframes:
        file, _, frames = spec.partition("@")
        source, target = _frames(frames, spec) if frames else (None, None)
        out.append(_keyframes(file, source, (), spec, target))
    if args.inbetween:
        start, end = args.inbetween
        out.append(Inbetween(_motion(start), _motion(end), (start, end)))
    if args.keep and not args.edit:
        raise ConfigError("--keep needs --edit MOTION")
    if args.edit:
        parts = [p.strip() for item in args.keep for p in item.split(",") if p.strip()]
        if not parts:
            raise ConfigError("--edit needs --keep PARTS (e.g. --keep lower_body)")
        out.append(KeepParts(_motion(args.edit), tuple(parts), args.edit))
    if args.path:
        out.append(read_path(args.path))
    for spec in args.joint:
        name, seconds, position = _joint(spec)
        out.append(JointTarget(name, seconds, position))
    for entry in extra or []:
        out.append(_entry(entry, extra_file))
    if args.constraints:
        for entry in read_constraint_file(args.constraints):
            out.append(_entry(entry, Path(args.constraints)))
    return out


def _motion(path: str) -> Any:
    from motioncraft.motion.motion import Motion

    if not Path(path).is_file():
        raise InputFileError("motion file not found", path=path)
    return Motion.load(path)


def _keyframes(
    file: str, frames: list[int] | None, parts: tuple[str, ...], spec: str, at: list[int] | None = None
) -> Any:
    from motioncraft.generation.constraints import Keyframes

    motion = _motion(file)
    if frames is not None:
        beyond = [f for f in frames if f >= motion.num_frames]
        if beyond:
            raise ConfigError(
                f"--keyframes {spec}: frame {beyond[0]} is beyond the end of {file} ({motion.num_frames} frames)"
            )
    return Keyframes.from_motion(motion, frames, at=at, parts=parts, source=spec)


def _frames(text: str, spec: str) -> tuple[list[int], list[int] | None]:
    """``(source frames, target frames or None)`` of ``0,45,90`` or ``0:30,10:60`` (all pairs or none)."""
    items = [v.strip() for v in text.split(",") if v.strip()]
    pairs = [item.partition(":") for item in items]
    remapped = [bool(sep) for _, sep, _ in pairs]
    example = "e.g. FILE@0,45,90 or FILE@0:30,10:60"
    if any(remapped) and not all(remapped):
        raise ConfigError(f"--keyframes {spec!r}: give every frame as SRC:DST or none, {example}")
    try:
        source = [int(a) for a, _, _ in pairs]
        target = [int(b) for _, _, b in pairs] if all(remapped) else None
    except ValueError:
        raise ConfigError(f"--keyframes {spec!r}: frames must be comma-separated integers, {example}") from None
    if not source or any(f < 0 for f in [*source, *(target or [])]):
        raise ConfigError(f"--keyframes {spec!r}: frames must be non-negative integers, {example}")
    return source, target


def _joint(spec: str) -> tuple[str, float, tuple[float, float, float]]:
    head, sep, xyz = spec.partition("=")
    name, at, seconds = head.partition("@")
    try:
        if not (sep and at):
            raise ValueError
        values = tuple(float(v) for v in xyz.split(","))
        t = float(seconds)
        if len(values) != 3 or not all(math.isfinite(v) for v in (*values, t)):
            raise ValueError
    except ValueError:
        raise ConfigError(
            f"--joint must look like NAME@SECONDS=X,Y,Z (e.g. right_wrist@2.0=0.3,1.1,0.4), got {spec!r}"
        ) from None
    return name.strip(), t, values


def read_path(path: str | Path) -> Any:
    """A root path from a CSV of ``seconds,x,z[,heading]`` rows (one header line allowed)."""
    import torch

    from motioncraft.generation.constraints import RootPath
    from motioncraft.motion.layout import FPS

    path = Path(path)
    lines = read_text_file(path, "path file").splitlines()
    rows: list[list[float]] = []
    width = None
    for number, line in enumerate(lines, start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        cells = [c.strip() for c in line.split(",")]
        try:
            values = [float(c) for c in cells]
        except ValueError:
            if not rows and width is None:  # a header
                width = len(cells)
                continue
            raise InputFileError(
                f"line {number}: expected numbers 'seconds,x,z[,heading]', got {line[:60]!r}", path=path
            ) from None
        if len(values) not in (3, 4) or (width is not None and len(values) != width):
            raise InputFileError(
                f"line {number}: expected 3 columns (seconds,x,z) or 4 (seconds,x,z,heading), got {len(values)}",
                path=path,
            )
        if rows and len(values) != len(rows[0]):
            raise InputFileError(
                f"line {number}: {len(values)} columns where earlier rows have {len(rows[0])}", path=path
            )
        if not all(math.isfinite(v) for v in values):
            raise InputFileError(f"line {number}: non-finite value (NaN or inf)", path=path)
        rows.append(values)
    if not rows:
        raise InputFileError("path file has no points", path=path)
    data = torch.tensor(rows, dtype=torch.float32)
    frames = [round(float(s) * FPS) for s in data[:, 0]]
    if any(f < 0 for f in frames):
        raise InputFileError("path times must be >= 0 seconds", path=path)
    if len(set(frames)) != len(frames):
        raise InputFileError("two path points fall on the same frame", path=path)
    headings = data[:, 3] if data.shape[1] == 4 else None
    return RootPath(data[:, 1:3], frames, headings, str(path))


def read_constraint_file(path: str | Path) -> list[dict[str, Any]]:
    """The entries of a YAML/JSON constraint file (a list of ``{type: ..., ...}`` mappings)."""
    path = Path(path)
    data = parse_json_or_yaml(read_text_file(path, "constraint file"), path, "not a constraint file")
    if isinstance(data, dict) and "constraints" in data:
        data = data["constraints"]
    return check_entries(data, path)


def check_entries(data: Any, path: Path) -> list[dict[str, Any]]:
    """``data`` as a list of constraint entries, or an :class:`InputFileError` naming ``path``."""
    types = ", ".join(ENTRY_KEYS)
    if not isinstance(data, list) or not data or not all(isinstance(d, dict) for d in data):
        raise InputFileError(f"not a constraint file: expected a list of {{type: {types}, ...}} entries", path=path)
    for i, entry in enumerate(data, start=1):
        kind = entry.get("type")
        if kind not in ENTRY_KEYS:
            raise InputFileError(f"entry {i}: unknown constraint type {kind!r}; expected one of {types}", path=path)
        unknown = sorted(set(entry) - ENTRY_KEYS[kind] - {"type"})
        if unknown:
            raise InputFileError(f"entry {i} ({kind}): unknown key(s) {', '.join(unknown)}", path=path)
    return data


def _entry(entry: dict[str, Any], base: Path | None) -> Any:
    import torch

    from motioncraft.generation.constraints import Inbetween, JointTarget, KeepParts, RootPath
    from motioncraft.motion.layout import FPS

    def file(key: str) -> str:
        value = entry.get(key)
        if not isinstance(value, str):
            raise ConfigError(f"{entry['type']} constraint needs '{key}: FILE'")
        p = Path(value)
        return str(p if p.is_absolute() or base is None else base.parent / p)

    def names(key: str) -> tuple[str, ...]:
        value = entry.get(key, [])
        items = value.split(",") if isinstance(value, str) else value
        return tuple(str(v).strip() for v in items if str(v).strip())

    kind = entry["type"]
    try:
        if kind == "keyframes":
            frames, at = entry.get("frames"), entry.get("at")
            chosen = None if frames is None else [int(f) for f in frames]
            targets = None if at is None else [int(f) for f in at]
            return _keyframes(file("motion"), chosen, names("parts"), entry["motion"], targets)
        if kind == "inbetween":
            return Inbetween(_motion(file("start")), _motion(file("end")), (entry["start"], entry["end"]))
        if kind == "edit":
            if not names("keep"):
                raise ConfigError("edit constraint needs 'keep: [PARTS]'")
            return KeepParts(_motion(file("motion")), names("keep"), entry["motion"])
        if kind == "path":
            if "file" in entry:
                return read_path(file("file"))
            points = torch.tensor(entry["points"], dtype=torch.float32)
            if points.ndim != 2 or points.shape[1] not in (3, 4):
                raise ConfigError("path 'points' must be rows [seconds, x, z] or [seconds, x, z, heading]")
            if not torch.isfinite(points).all():
                raise ConfigError("path 'points' has non-finite values")
            frames = [round(float(s) * FPS) for s in points[:, 0]]
            return RootPath(points[:, 1:3], frames, points[:, 3] if points.shape[1] == 4 else None, "points")
        position = [float(v) for v in entry["position"]]
        return JointTarget(str(entry["joint"]), float(entry["seconds"]), position)
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"{kind} constraint is malformed ({exc!r})") from None
