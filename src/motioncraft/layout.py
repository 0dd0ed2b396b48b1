"""The MC-Bench whole-body layout: 322 values a frame at 30 fps (Motion-X order).

Everything that touches a motion tensor refers to these names instead of raw indices. It sits at the bottom of
the layers (ARCHITECTURE.md) so that ``skeleton/`` can read frames and ``motion/`` can use the skeleton;
:mod:`motioncraft.motion.layout` re-exports it under the name most of the code base imports.
The 12 body-part tokens group the 322 values for the MC-Attn backbone; see docs/design.md §2.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType

import torch

__all__ = [
    "FPS",
    "FRAME_DIM",
    "LOCAL_PARTS",
    "NEUTRAL_VALUE",
    "NUM_BETAS",
    "NUM_BODY_JOINTS",
    "NUM_EXPRESSION",
    "NUM_FACE_SHAPE",
    "NUM_HAND_JOINTS",
    "NUM_PARTS",
    "PARTS",
    "PART_BY_NAME",
    "PART_GROUPS",
    "PART_NAMES",
    "ROTATION_SLICES",
    "SLICES",
    "BodyPart",
    "dim_mask",
    "joint_dims",
    "merge_parts",
    "part",
    "part_index",
    "part_mask",
    "parts_dims",
    "split_parts",
]

FRAME_DIM = 322
FPS = 30.0
#: The value every absent frame value (``present`` False) holds: rest pose, neutral face, mean shape.
NEUTRAL_VALUE = 0.0

#: Contiguous slices of one frame, in storage order.
SLICES: MappingProxyType[str, slice] = MappingProxyType(
    {
        "root_orient": slice(0, 3),
        "pose_body": slice(3, 66),
        "pose_hand": slice(66, 156),
        "pose_jaw": slice(156, 159),
        "face_expr": slice(159, 209),
        "face_shape": slice(209, 309),
        "trans": slice(309, 312),
        "betas": slice(312, 322),
    }
)

NUM_BODY_JOINTS = 21
NUM_HAND_JOINTS = 15
NUM_EXPRESSION = 50
NUM_FACE_SHAPE = 100
NUM_BETAS = 10

#: Slices that hold axis-angle rotations (3 values per joint).
ROTATION_SLICES = ("root_orient", "pose_body", "pose_hand", "pose_jaw")


def joint_dims(smplx_joint: int) -> slice:
    """The 3 axis-angle values of SMPL-X joint ``smplx_joint`` (0..22; 25..54 hands).

    Joint 0 is the root orientation, 1..21 the body, 22 the jaw, 25..54 the fingers
    (left hand first). Eyes (23, 24) are not stored.
    """
    if smplx_joint == 0:
        return SLICES["root_orient"]
    if 1 <= smplx_joint <= 21:
        start = 3 + 3 * (smplx_joint - 1)
    elif smplx_joint == 22:
        start = 156
    elif 25 <= smplx_joint <= 54:
        start = 66 + 3 * (smplx_joint - 25)
    else:
        raise ValueError(f"SMPL-X joint {smplx_joint} is not stored in the MC-Bench layout (eyes are dropped)")
    return slice(start, start + 3)


@dataclass(frozen=True)
class BodyPart:
    """One body-part token: which frame values it reads and which SMPL-X joints they drive."""

    name: str
    index: int
    dims: tuple[int, ...]
    joints: tuple[int, ...]

    @property
    def dim(self) -> int:
        return len(self.dims)


def _joint_indices(joints: tuple[int, ...]) -> tuple[int, ...]:
    out: list[int] = []
    for j in joints:
        out.extend(range(joint_dims(j).start, joint_dims(j).stop))
    return tuple(out)


def _span(name: str) -> tuple[int, ...]:
    return tuple(range(SLICES[name].start, SLICES[name].stop))


_PART_DEFS: tuple[tuple[str, tuple[int, ...], tuple[int, ...]], ...] = (
    ("head", _joint_indices((12, 15, 22)), (12, 15, 22)),
    ("spine", _joint_indices((3, 6, 9)), (3, 6, 9)),
    ("left_arm", _joint_indices((13, 16, 18, 20)), (13, 16, 18, 20)),
    ("right_arm", _joint_indices((14, 17, 19, 21)), (14, 17, 19, 21)),
    ("left_leg", _joint_indices((1, 4, 7, 10)), (1, 4, 7, 10)),
    ("right_leg", _joint_indices((2, 5, 8, 11)), (2, 5, 8, 11)),
    ("root", _joint_indices((0,)) + _span("betas"), (0,)),
    ("trans", _span("trans"), ()),
    ("face", _span("face_expr") + _span("face_shape"), ()),
    ("left_hand", tuple(range(66, 111)), tuple(range(25, 40))),
    ("right_hand", tuple(range(111, 156)), tuple(range(40, 55))),
    ("global", tuple(range(FRAME_DIM)), tuple(range(23)) + tuple(range(25, 55))),
)

#: The 12 body-part tokens, in token order.
PARTS: tuple[BodyPart, ...] = tuple(BodyPart(n, i, d, j) for i, (n, d, j) in enumerate(_PART_DEFS))
PART_NAMES: tuple[str, ...] = tuple(p.name for p in PARTS)
NUM_PARTS = len(PARTS)
PART_BY_NAME: MappingProxyType[str, BodyPart] = MappingProxyType({p.name: p for p in PARTS})
#: The parts other than ``global``; together they cover every frame value exactly once.
LOCAL_PARTS: tuple[BodyPart, ...] = tuple(p for p in PARTS if p.name != "global")


def part(name: str) -> BodyPart:
    """Look up a body part by name, with an error that lists the valid names."""
    try:
        return PART_BY_NAME[name]
    except KeyError:
        raise KeyError(f"unknown body part {name!r}; expected one of {', '.join(PART_NAMES)}") from None


#: Named groups of body-part tokens, for editing (keep the legs, regenerate the rest). ``root`` the token is the
#: root orientation and the body shape; ``trajectory`` adds the root translation; ``lower_body`` keeps both, so
#: kept legs keep the ground contact they had.
PART_GROUPS: MappingProxyType[str, tuple[str, ...]] = MappingProxyType(
    {
        "lower_body": ("left_leg", "right_leg", "root", "trans"),
        "upper_body": ("spine", "head", "left_arm", "right_arm", "left_hand", "right_hand"),
        "legs": ("left_leg", "right_leg"),
        "arms": ("left_arm", "right_arm"),
        "hands": ("left_hand", "right_hand"),
        "trajectory": ("root", "trans"),
        "body": ("head", "spine", "left_arm", "right_arm", "left_leg", "right_leg", "root", "trans"),
    }
)


def parts_dims(names: tuple[str, ...] | list[str]) -> tuple[int, ...]:
    """Sorted frame dims of body-part tokens and :data:`PART_GROUPS` ``names`` (``KeyError`` naming an unknown one)."""
    dims: set[int] = set()
    for name in names:
        members = PART_GROUPS.get(name, (name,))
        for member in members:
            if member not in PART_BY_NAME:
                valid = ", ".join((*PART_NAMES, *PART_GROUPS))
                raise KeyError(f"unknown body part {name!r}; expected one of {valid}")
            dims.update(PART_BY_NAME[member].dims)
    return tuple(sorted(dims))


def part_index(name: str) -> torch.Tensor:
    """Long tensor of the frame dims read by part ``name``."""
    return torch.tensor(part(name).dims, dtype=torch.long)


def split_parts(x: torch.Tensor) -> dict[str, torch.Tensor]:
    """Split ``(..., 322)`` into a dict of per-part tensors ``(..., part.dim)`` (``global`` included)."""
    _check_last_dim(x)
    return {p.name: x[..., list(p.dims)] for p in PARTS}


def merge_parts(parts: dict[str, torch.Tensor]) -> torch.Tensor:
    """Inverse of :func:`split_parts` using only the local parts (``global`` is ignored)."""
    missing = [p.name for p in LOCAL_PARTS if p.name not in parts]
    if missing:
        raise KeyError(f"merge_parts needs every local part; missing {', '.join(missing)}")
    first = parts[LOCAL_PARTS[0].name]
    out = first.new_empty(*first.shape[:-1], FRAME_DIM)
    for p in LOCAL_PARTS:
        t = parts[p.name]
        if t.shape[-1] != p.dim:
            raise ValueError(f"part {p.name!r} has {t.shape[-1]} values, expected {p.dim}")
        out[..., list(p.dims)] = t
    return out


def dim_mask(present: dict[str, bool] | tuple[str, ...] | list[str] | None = None) -> torch.Tensor:
    """Boolean ``(322,)`` mask of the frame values a dataset actually has.

    ``present`` names the storage slices (``SLICES`` keys) or local parts that are present,
    or maps names to booleans; ``None`` means everything is present.
    """
    if present is None:
        return torch.ones(FRAME_DIM, dtype=torch.bool)
    if isinstance(present, dict):
        mask = torch.ones(FRAME_DIM, dtype=torch.bool)
        for name, keep in present.items():
            if not keep:
                mask[_dims_of(name)] = False
        return mask
    mask = torch.zeros(FRAME_DIM, dtype=torch.bool)
    for name in present:
        mask[_dims_of(name)] = True
    return mask


def part_mask(dims_present: torch.Tensor) -> torch.Tensor:
    """Per-part presence ``(..., 12)`` from a per-dim mask ``(..., 322)``: a part is present if any dim is."""
    _check_last_dim(dims_present)
    return torch.stack([dims_present[..., list(p.dims)].any(-1) for p in PARTS], dim=-1)


def _dims_of(name: str) -> list[int]:
    if name in SLICES:
        s = SLICES[name]
        return list(range(s.start, s.stop))
    return list(part(name).dims)


def _check_last_dim(x: torch.Tensor) -> None:
    if x.shape[-1] != FRAME_DIM:
        raise ValueError(
            f"expected a tensor whose last dimension is {FRAME_DIM} (MC-Bench layout), got {tuple(x.shape)}"
        )
