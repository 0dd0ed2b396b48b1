"""BVH export of whole-body SMPL-X motion (55 joints, fingers included) and a checked BVH reader.

What the written file contains, so that Blender, MotionBuilder, Unity and friends import it as is:

* **Hierarchy**: all 55 SMPL-X joints under their SMPL-X names (``pelvis`` ... ``right_thumb3``), jaw and
  eyes as leaf joints of ``head``. Offsets are the rest-pose bone vectors of :func:`rest_joints` for the
  motion's body shape (the betas averaged over frames: a BVH skeleton cannot change bone lengths).
  Leaf joints get an ``End Site`` half their own bone long (jaw: towards the chin; eyes: 2 cm forward) so
  that every joint becomes a bone with a sensible length.
* **Units**: metres by default (``unit="m"``). Blender's importer (scale 1.0) then makes a figure about
  1.7 m tall in Blender units = metres. ``unit="cm"`` multiplies every offset and position by 100 for tools
  that expect centimetres (MotionBuilder, Maya, CMU-style files).
* **Axes**: the motion's own frame, which MotionCraft defines as the SMPL-X model frame: +Y up, the rest
  body faces +Z, +X is the subject's left. Nothing is re-centred; ``ground=True`` shifts the motion
  vertically so that the estimated floor under the soles is at y = 0.
* **Channels**: the root has ``Xposition Yposition Zposition`` (its absolute position, i.e. the rest
  pelvis plus ``trans``, as Blender and bvhio read it) followed by its rotation; every other joint has three
  rotation channels. The default order is ``Zrotation Xrotation Yrotation`` (``rotation_order="ZXY"``):
  intrinsic, ``R = Rz @ Rx @ Ry`` acting on column vectors, angles in degrees. ZXY keeps the frequent
  large elbow and finger bends (about the bone's Y/Z axes) away from the gimbal-locked middle axis. Any of
  the six orders can be chosen. Each angle track is unwrapped over time (360 degree jumps removed), so
  animation curves do not spin.
* **Frame Time**: ``1 / motion.fps`` written with full float precision (``repr``).

Why the text is written here and not with ``bvhio.writeBvh``: bvhio converts every keyframe quaternion to
Euler angles one at a time in float32 glm with an ``atan2(m, sqrt(1 - m^2))`` middle angle, which loses
~1e-3 rad near gimbal lock and takes a Python call per joint and frame. Here the conversion is batched in
float64 with roma (which handles the degenerate case) and the motion block is written with numpy.
**bvhio** (the ``export`` extra) is used to read files back (:func:`read_bvh`), which the tests do for our
files and for real CMU BVH files.
"""

from __future__ import annotations

import itertools
import math
import re
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

import numpy as np
import torch

from motioncraft.errors import ConfigError, InputFileError, MotionCraftError
from motioncraft.geometry.rotations import axis_angle_to_matrix, quaternion_to_matrix, roma
from motioncraft.io.atomic import atomic_path
from motioncraft.motion.layout import SLICES
from motioncraft.motion.motion import Motion
from motioncraft.skeleton import JOINT_NAMES, PARENTS, sole_floor_height
from motioncraft.skeleton.fk import local_axis_angle
from motioncraft.skeleton.rest_pose import rest_joints

__all__ = [
    "BVH_UNITS",
    "ROTATION_ORDERS",
    "BvhMotion",
    "BvhSkeleton",
    "bvh_channels",
    "read_bvh",
    "smplx_bvh_skeleton",
    "write_bvh",
]

#: Length unit name -> metres-to-unit factor.
BVH_UNITS: Mapping[str, float] = MappingProxyType({"m": 1.0, "cm": 100.0})
#: The six Tait-Bryan orders BVH files use (intrinsic, first letter applied outermost).
ROTATION_ORDERS: tuple[str, ...] = tuple("".join(p) for p in itertools.permutations("XYZ"))
#: End-site offsets (metres, rest frame) for leaf joints whose bone direction is not meaningful.
_END_SITES: Mapping[str, tuple[float, float, float]] = MappingProxyType(
    {"jaw": (0.0, -0.06, 0.07), "left_eye": (0.0, 0.0, 0.02), "right_eye": (0.0, 0.0, 0.02)}
)
_LEAF_FRACTION = 0.5  # other leaves: end site along their own bone, this fraction of its length
_VALUE_FORMAT = "%.6f"  # 1e-6 degree (2e-8 rad) and 1e-6 unit (1 micrometre in metres)


@dataclass(frozen=True, eq=False)
class BvhSkeleton:
    """A BVH hierarchy: names, parents (parents precede children), offsets and leaf end sites, in file units."""

    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray  # (J, 3): bone vector from the parent; the root's is its rest position
    end_sites: Mapping[int, np.ndarray]  # leaf joint -> (3,) end-site offset

    @property
    def num_joints(self) -> int:
        return len(self.names)

    @property
    def order(self) -> tuple[int, ...]:
        """Joints in the depth-first order of the file (children in index order)."""
        children: dict[int, list[int]] = {j: [] for j in range(self.num_joints)}
        for j, p in enumerate(self.parents):
            if p >= 0:
                children[p].append(j)
        out: list[int] = []
        stack = [j for j, p in enumerate(self.parents) if p < 0][::-1]
        while stack:
            j = stack.pop()
            out.append(j)
            stack.extend(reversed(children[j]))
        return tuple(out)

    def rest_positions(self) -> np.ndarray:
        """Rest-pose joint positions ``(J, 3)`` (offsets accumulated down the tree)."""
        pos = np.zeros_like(self.offsets)
        for j in range(self.num_joints):
            p = self.parents[j]
            pos[j] = self.offsets[j] + (pos[p] if p >= 0 else 0.0)
        return pos

    def rest_height(self, axis: int = 1) -> float:
        """Extent of the rest skeleton along ``axis`` (joints and end sites): the imported armature's height."""
        pos = self.rest_positions()
        ends = [pos[j] + site for j, site in self.end_sites.items()]
        points = np.concatenate([pos, np.asarray(ends).reshape(-1, 3)])
        return float(points[:, axis].max() - points[:, axis].min())


@dataclass(frozen=True, eq=False)
class BvhMotion:
    """A BVH file as read by :func:`read_bvh`.

    ``rotations`` are the joints' local rotation matrices ``(F, J, 3, 3)`` (column vectors, composed from
    the Euler channels in each joint's channel order); ``positions`` ``(F, J, 3)`` are the position channels
    where a joint has them and its offset otherwise (the root's absolute position, as Blender reads it).
    """

    skeleton: BvhSkeleton
    channels: tuple[tuple[str, ...], ...]
    rotations: np.ndarray
    positions: np.ndarray
    frame_time: float

    @property
    def num_frames(self) -> int:
        return int(self.rotations.shape[0])

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time


def smplx_bvh_skeleton(betas: torch.Tensor | None = None, *, unit: str = "m") -> BvhSkeleton:
    """The 55-joint SMPL-X BVH hierarchy for body shape ``betas`` ``(B,)`` (neutral if None), in ``unit``."""
    scale = _unit_scale(unit)
    rest = rest_joints(None if betas is None else betas.detach().to("cpu", torch.float64), dtype=torch.float64).numpy()
    parents = np.asarray(PARENTS)
    offsets = rest - np.where(parents[:, None] >= 0, rest[np.maximum(parents, 0)], 0.0)
    leaves = sorted(set(range(len(PARENTS))) - set(PARENTS))
    end_sites = {}
    for j in leaves:
        fixed = _END_SITES.get(JOINT_NAMES[j])
        end_sites[j] = scale * (np.asarray(fixed) if fixed is not None else _LEAF_FRACTION * offsets[j])
    return BvhSkeleton(JOINT_NAMES, PARENTS, scale * offsets, MappingProxyType(end_sites))


def bvh_channels(
    motion: Motion, skeleton: BvhSkeleton, *, rotation_order: str = "ZXY", unit: str = "m", ground: bool = False
) -> np.ndarray:
    """The BVH motion block ``(F, 3 + 3 * 55)`` float64: root position then each joint's Euler angles (degrees).

    Joints appear in ``skeleton.order``; angles in ``rotation_order`` and unwrapped over frames.
    """
    order = _check_order(rotation_order)
    data = motion.data.detach().to("cpu", torch.float64)
    rotmats = axis_angle_to_matrix(local_axis_angle(data))  # (F, 55, 3, 3)
    euler = roma.rotmat_to_euler(order, rotmats, degrees=True).numpy()  # (F, 55, 3) in channel order
    euler = np.unwrap(euler, period=360.0, axis=0)
    root = skeleton.offsets[0] + _unit_scale(unit) * data[:, SLICES["trans"]].numpy()
    if ground:
        root[:, 1] -= _unit_scale(unit) * sole_floor_height(data)
    return np.concatenate([root, euler[:, list(skeleton.order)].reshape(len(data), -1)], axis=1)


def write_bvh(
    motion: Motion,
    path: str | Path,
    *,
    unit: str = "m",
    rotation_order: str = "ZXY",
    ground: bool = False,
    overwrite: bool = False,
) -> Path:
    """Write ``motion`` as a 55-joint BVH file (see the module docstring for every convention); returns the path."""
    order = _check_order(rotation_order)
    motion = motion.neutralized()  # absent joints (e.g. a model without jaw or fingers) at rest
    skeleton = smplx_bvh_skeleton(motion.betas.detach().to(torch.float64).mean(0), unit=unit)
    values = bvh_channels(motion, skeleton, rotation_order=order, unit=unit, ground=ground)
    path = Path(path)
    with atomic_path(path, overwrite=overwrite) as tmp, open(tmp, "w", encoding="ascii", newline="\n") as fh:
        fh.write(_hierarchy_text(skeleton, order))
        fh.write(f"MOTION\nFrames: {len(values)}\nFrame Time: {1.0 / motion.fps!r}\n")
        np.savetxt(fh, values, fmt=_VALUE_FORMAT, delimiter=" ")
    return path


def read_bvh(path: str | Path) -> BvhMotion:
    """Read a BVH file with bvhio; every malformed file raises :class:`InputFileError` naming it.

    The structure is checked first (balanced braces, a ``MOTION`` section, as many frame lines as
    ``Frames:`` announces, each with one value per channel): bvhio loops forever on a file that ends early.
    """
    bvhio = _bvhio()
    path = Path(path)
    _check_structure(path)
    try:
        container = bvhio.readAsBvh(str(path))
    except (SyntaxError, ValueError, IndexError, OSError) as exc:
        raise InputFileError(
            f"is not a valid BVH file ({exc.msg if isinstance(exc, SyntaxError) else exc})", path=path
        ) from None
    layout = container.Root.layout()
    joints = [entry[0] for entry in layout]
    index = {id(j): i for i, j in enumerate(joints)}
    parents = [-1] * len(joints)
    for j in joints:
        for child in j.Children:
            parents[index[id(child)]] = index[id(j)]
    names = tuple(j.Name for j in joints)
    offsets = np.array([[j.Offset.x, j.Offset.y, j.Offset.z] for j in joints], dtype=np.float64)
    end_sites = {i: np.array([j.EndSite.x, j.EndSite.y, j.EndSite.z]) for i, j in enumerate(joints) if not j.Children}
    frames = container.FrameCount
    quats = np.array([[(k.Rotation.x, k.Rotation.y, k.Rotation.z, k.Rotation.w) for k in j.Keyframes] for j in joints])
    pos = np.array([[(k.Position.x, k.Position.y, k.Position.z) for k in j.Keyframes] for j in joints])
    quats = quats.reshape(len(joints), frames, 4).transpose(1, 0, 2)
    rotations = quaternion_to_matrix(torch.from_numpy(quats.astype(np.float64))).numpy()
    if not container.FrameTime > 0:
        raise InputFileError(f"has a non-positive Frame Time ({container.FrameTime})", path=path)
    skeleton = BvhSkeleton(names, tuple(parents), offsets, MappingProxyType(end_sites))
    channels = tuple(tuple(j.Channels) for j in joints)
    return BvhMotion(
        skeleton,
        channels,
        rotations,
        pos.reshape(len(joints), frames, 3).transpose(1, 0, 2),
        float(container.FrameTime),
    )


# --------------------------------------------------------------------------- helpers
def _unit_scale(unit: str) -> float:
    try:
        return BVH_UNITS[unit]
    except KeyError:
        raise ConfigError(f"unknown BVH unit {unit!r}; expected one of {', '.join(BVH_UNITS)}") from None


def _check_order(order: str) -> str:
    if order not in ROTATION_ORDERS:
        raise ConfigError(f"unknown BVH rotation order {order!r}; expected one of {', '.join(ROTATION_ORDERS)}")
    return order


def _hierarchy_text(skeleton: BvhSkeleton, order: str) -> str:
    rotation = " ".join(f"{axis}rotation" for axis in order)
    children: dict[int, list[int]] = {j: [] for j in range(skeleton.num_joints)}
    for j, p in enumerate(skeleton.parents):
        if p >= 0:
            children[p].append(j)
    lines = ["HIERARCHY"]

    def vec(v: np.ndarray) -> str:
        return " ".join(_VALUE_FORMAT % x for x in v)

    def emit(j: int, depth: int) -> None:
        pad = "  " * depth
        is_root = skeleton.parents[j] < 0
        lines.append(f"{pad}{'ROOT' if is_root else 'JOINT'} {skeleton.names[j]}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {vec(skeleton.offsets[j])}")
        if is_root:
            lines.append(f"{pad}  CHANNELS 6 Xposition Yposition Zposition {rotation}")
        else:
            lines.append(f"{pad}  CHANNELS 3 {rotation}")
        for child in children[j]:
            emit(child, depth + 1)
        if j in skeleton.end_sites:
            site = vec(skeleton.end_sites[j])
            lines.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {site}", f"{pad}  }}"])
        lines.append(f"{pad}}}")

    for root in (j for j, p in enumerate(skeleton.parents) if p < 0):
        emit(root, 0)
    return "\n".join(lines) + "\n"


_CHANNEL_COUNT = re.compile(r"^\s*CHANNELS\s+(\d+)", re.MULTILINE | re.IGNORECASE)


def _check_structure(path: Path) -> None:
    if not path.exists():
        raise InputFileError("does not exist", path=path)
    if not path.is_file():
        raise InputFileError("is not a regular file, expected a .bvh file", path=path)
    try:
        text = path.read_text(encoding="utf-8", errors="strict")
    except UnicodeDecodeError:
        raise InputFileError("is not a text BVH file (not UTF-8/ASCII text)", path=path) from None
    except OSError as exc:
        raise InputFileError(f"cannot be read ({exc.strerror or exc})", path=path) from None
    head, sep, motion = text.partition("MOTION")
    if not head.lstrip().startswith("HIERARCHY") or not sep:
        raise InputFileError("is not a BVH file (expected a HIERARCHY section followed by MOTION)", path=path)
    if head.count("{") != head.count("}") or "{" not in head:
        raise InputFileError("has an incomplete HIERARCHY section (unbalanced braces; truncated?)", path=path)
    num_channels = sum(int(n) for n in _CHANNEL_COUNT.findall(head))
    lines = [line.split() for line in motion.splitlines()]
    lines = [tokens for tokens in lines if tokens]
    if len(lines) < 2 or lines[0][:1] != ["Frames:"] or lines[1][:2] != ["Frame", "Time:"]:
        raise InputFileError("has a malformed MOTION header (expected 'Frames: N' and 'Frame Time: T')", path=path)
    try:
        frames = int(lines[0][1])
    except (IndexError, ValueError):
        raise InputFileError(f"has an invalid frame count {' '.join(lines[0][1:])!r}", path=path) from None
    data = lines[2:]
    if frames < 1 or len(data) < frames:
        raise InputFileError(f"announces {frames} frames but holds {len(data)} frame lines (truncated?)", path=path)
    bad = next((i for i, row in enumerate(data[:frames]) if len(row) != num_channels), None)
    if bad is not None:
        raise InputFileError(
            f"frame {bad} has {len(data[bad])} values but the hierarchy declares {num_channels} channels", path=path
        )
    if any(not math.isfinite(v) for v in _floats(path, data[:frames])):
        raise InputFileError("has non-finite values in its MOTION section", path=path)


def _floats(path: Path, rows: list[list[str]]) -> np.ndarray:
    try:
        return np.asarray([float(v) for row in rows for v in row])
    except ValueError as exc:
        raise InputFileError(f"has a non-numeric value in its MOTION section ({exc})", path=path) from None


def _bvhio():
    try:
        with warnings.catch_warnings():  # bvhio does "import glm", which PyGLM >= 2.8 flags as pending deprecation
            warnings.simplefilter("ignore", PendingDeprecationWarning)
            import bvhio
    except ImportError:
        raise MotionCraftError("reading BVH files needs bvhio: pip install 'motioncraft[bvh-import]'") from None
    return bvhio
