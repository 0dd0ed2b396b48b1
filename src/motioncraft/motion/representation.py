"""How the model sees a window of motion: canonical ground-plane frame and root velocity.

Files and datasets keep the 322-value layout (absolute root translation in metres, Y up). What the denoiser
predicts can differ in two ways, each a :class:`MotionRepresentation` field recorded in the model's config:

* ``canonical``: every window is moved so that its first frame stands at the ground-plane origin facing +Z
  (a rotation about the vertical axis and a shift in x/z; height untouched). The model then never has to
  guess where in the world a crop of a training clip happened to be, and "walk forward" always means +Z.
* ``root="velocity"``: the root translation slot holds the per-frame ground-plane step ``(dx, height, dz)``
  instead of the position (frame 0 has step 0). One global std for a position that moves metres over a
  clip turns an x0 error of a few percent into centimetres of jitter every frame; a step has a spread of
  about a centimetre, so the same relative error is sub-millimetre, and the path is its running sum.

:meth:`MotionRepresentation.encode` maps raw windows to the model's values and returns each window's
:class:`Anchor` (where its first frame stood and which way it faced); :meth:`~MotionRepresentation.decode`
inverts it exactly (up to float rounding of the running sum). The rotation is about the vertical axis
through the first frame's translation point, the same in both directions, so the inverse is exact; it
treats the translation as the body's position (SMPL-X rotates about the pelvis joint, which sits a few
millimetres off that axis in x/z, so a canonical window is that offset away from a rigid turn — harmless
for learning, and undone exactly).

The math here is plain torch (no roma): generation runs it every window, and importing roma costs about a
second of ``motioncraft generate``'s cold start.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal, get_args

import torch
from torch import Tensor

from motioncraft.errors import ConfigError
from motioncraft.motion.layout import FRAME_DIM, SLICES

RootEncoding = Literal["absolute", "velocity"]
ROOT_ENCODINGS: tuple[str, ...] = get_args(RootEncoding)

_ORIENT = SLICES["root_orient"]
_TRANS = SLICES["trans"]
#: the values a representation may change; every other value passes through unchanged
CHANGED_DIMS: tuple[int, ...] = (*range(_ORIENT.start, _ORIENT.stop), *range(_TRANS.start, _TRANS.stop))
#: model values holding ground-plane root steps under ``root="velocity"`` (x and z of the translation slot)
STEP_DIMS: tuple[int, ...] = (_TRANS.start, _TRANS.start + 2)
#: the model value holding the root height (absolute under every encoding)
HEIGHT_DIM: int = _TRANS.start + 1


@dataclass(frozen=True)
class Anchor:
    """Where each window of a batch stood: ground-plane ``origin`` ``(B, 3)`` (y = 0) and heading ``yaw`` ``(B,)``."""

    origin: Tensor
    yaw: Tensor

    @classmethod
    def identity(
        cls, batch: int, *, device: torch.device | str | None = None, dtype: torch.dtype = torch.float32
    ) -> Anchor:
        """Windows at the world origin facing +Z (a generated motion's first window)."""
        return cls(torch.zeros(batch, 3, device=device, dtype=dtype), torch.zeros(batch, device=device, dtype=dtype))

    def __getitem__(self, rows: Any) -> Anchor:
        return Anchor(self.origin[rows], self.yaw[rows])


@dataclass(frozen=True)
class MotionRepresentation:
    """Raw 322-value windows <-> the values the denoiser models (see the module docstring).

    The default (``canonical=False, root="absolute"``) is the identity: models trained before the
    representation existed load with it.
    """

    canonical: bool = False
    root: RootEncoding = "absolute"

    def __post_init__(self) -> None:
        if self.root not in ROOT_ENCODINGS:
            raise ConfigError(f"unknown root encoding {self.root!r}; expected one of {', '.join(ROOT_ENCODINGS)}")

    @property
    def is_identity(self) -> bool:
        return not self.canonical and self.root == "absolute"

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> MotionRepresentation:
        data = dict(data or {})
        unknown = sorted(set(data) - {"canonical", "root"})
        if unknown:
            raise ConfigError(f"unknown motion representation field(s) {', '.join(unknown)}")
        return cls(canonical=bool(data.get("canonical", False)), root=data.get("root", "absolute"))

    # -- the two directions -----------------------------------------------------------------
    def encode(self, motion: Tensor, anchor: Anchor | None = None) -> tuple[Tensor, Anchor]:
        """Raw windows ``(B, F, 322)`` -> model values and each window's anchor.

        ``anchor`` defaults to the window's own first frame (canonical) or the world origin; pass one to
        express frames in another window's frame (e.g. the known frames of an outpainting window).
        """
        _check(motion)
        b = motion.shape[0]
        if anchor is None:
            anchor = self.anchor_of(motion)
        if self.is_identity:
            return motion, anchor
        out = motion.clone()
        orient, trans = motion[..., _ORIENT], motion[..., _TRANS]
        if self.canonical:
            yaw = -anchor.yaw.to(motion.dtype).view(b, 1)
            out[..., _ORIENT] = rotate_about_up(orient, yaw)
            trans = rotate_vectors_about_up(trans - anchor.origin.to(motion.dtype).view(b, 1, 3), yaw)
        if self.root == "velocity":
            if not self.canonical:
                trans = trans - anchor.origin.to(motion.dtype).view(b, 1, 3)
            steps = torch.diff(trans, dim=1, prepend=trans[:, :1])
            trans = torch.stack([steps[..., 0], trans[..., 1], steps[..., 2]], dim=-1)
        out[..., _TRANS] = trans
        return out, anchor

    def decode(self, values: Tensor, anchor: Anchor) -> Tensor:
        """Model values ``(B, F, 322)`` -> raw windows placed at ``anchor``."""
        _check(values)
        if self.is_identity:
            return values
        b = values.shape[0]
        out = values.clone()
        trans = values[..., _TRANS]
        if self.root == "velocity":
            steps = trans.clone()
            steps[:, 0, [0, 2]] = 0.0
            path = torch.cumsum(steps, dim=1)
            trans = torch.stack([path[..., 0], trans[..., 1], path[..., 2]], dim=-1)
            if not self.canonical:
                trans = trans + anchor.origin.to(values.dtype).view(b, 1, 3)
        if self.canonical:
            yaw = anchor.yaw.to(values.dtype).view(b, 1)
            out[..., _ORIENT] = rotate_about_up(values[..., _ORIENT], yaw)
            trans = rotate_vectors_about_up(trans, yaw) + anchor.origin.to(values.dtype).view(b, 1, 3)
        out[..., _TRANS] = trans
        return out

    def anchor_of(self, motion: Tensor) -> Anchor:
        """Each window's own anchor: its first frame's ground-plane position and heading (canonical), else
        the origin (the root position itself for ``root="velocity"``, so decoding puts it back)."""
        _check(motion)
        b = motion.shape[0]
        origin = torch.zeros(b, 3, dtype=motion.dtype, device=motion.device)
        yaw = torch.zeros(b, dtype=motion.dtype, device=motion.device)
        if self.canonical or self.root == "velocity":
            origin[:, 0] = motion[:, 0, _TRANS.start]
            origin[:, 2] = motion[:, 0, _TRANS.start + 2]
        if self.canonical:
            yaw = heading(motion[:, 0, _ORIENT])
        return Anchor(origin, yaw)


def _check(motion: Tensor) -> None:
    if motion.dim() != 3 or motion.shape[-1] != FRAME_DIM:
        raise ValueError(f"expected windows (batch, frames, {FRAME_DIM}), got {tuple(motion.shape)}")


# -- rotations about the vertical (Y) axis, plain torch ----------------------------------------
def _sinc_terms(angle: Tensor) -> tuple[Tensor, Tensor]:
    """``sin(a)/a`` and ``(1 - cos(a))/a²``, exact to float precision near 0."""
    small = angle < 1e-4
    safe = torch.where(small, torch.ones_like(angle), angle)
    a = torch.where(small, 1.0 - angle.square() / 6.0, torch.sin(safe) / safe)
    b = torch.where(small, 0.5 - angle.square() / 24.0, (1.0 - torch.cos(safe)) / safe.square())
    return a, b


def heading(axis_angle: Tensor) -> Tensor:
    """Yaw ``(...,)`` of root orientations ``(..., 3)``: the angle about +Y from +Z to the body's forward axis.

    The forward axis is the root's local +Z turned by the rotation (Rodrigues' formula); its ground-plane
    direction gives ``atan2(x, z)``. A body lying with its forward axis vertical has yaw 0.
    """
    angle = axis_angle.norm(dim=-1)
    a, b = _sinc_terms(angle)
    rx, ry, rz = axis_angle.unbind(-1)
    forward_x = a * ry + b * rx * rz
    forward_z = torch.cos(angle) + b * rz * rz
    return torch.atan2(forward_x, forward_z)


def rotate_vectors_about_up(vectors: Tensor, yaw: Tensor) -> Tensor:
    """``R_y(yaw) @ v`` for vectors ``(..., 3)``; ``yaw`` broadcasts against ``vectors[..., 0]``."""
    c, s = torch.cos(yaw), torch.sin(yaw)
    x, y, z = vectors.unbind(-1)
    return torch.stack([c * x + s * z, y.expand_as(c * x), c * z - s * x], dim=-1)


def rotate_about_up(axis_angle: Tensor, yaw: Tensor) -> Tensor:
    """Axis-angle of ``R_y(yaw) @ R(axis_angle)`` (turn a world orientation about the vertical axis).

    Quaternion product in closed form; the result is on the shortest arc (angle in ``[0, π]``).
    """
    angle = axis_angle.norm(dim=-1, keepdim=True)
    half = 0.5 * angle
    small = angle < 1e-4
    safe = torch.where(small, torch.ones_like(angle), angle)
    scale = torch.where(small, 0.5 - angle.square() / 48.0, torch.sin(half) / safe)  # sin(θ/2)/θ
    v = axis_angle * scale
    w = torch.cos(half)[..., 0]
    cy, sy = torch.cos(0.5 * yaw), torch.sin(0.5 * yaw)
    cy, sy = cy.expand_as(w), sy.expand_as(w)
    vx, vy, vz = v.unbind(-1)
    # (cy, 0, sy, 0) ⊗ (w, vx, vy, vz), scalar first
    qw = cy * w - sy * vy
    qx = cy * vx + sy * vz
    qy = cy * vy + sy * w
    qz = cy * vz - sy * vx
    sign = torch.where(qw < 0, -1.0, 1.0).to(qw.dtype)
    qw, qx, qy, qz = qw * sign, qx * sign, qy * sign, qz * sign
    vec = torch.stack([qx, qy, qz], dim=-1)
    norm = vec.norm(dim=-1, keepdim=True)
    half_out = torch.atan2(norm, qw.unsqueeze(-1))
    tiny = norm < 1e-7
    factor = torch.where(
        tiny, 2.0 / qw.unsqueeze(-1).clamp_min(1e-7), 2.0 * half_out / torch.where(tiny, torch.ones_like(norm), norm)
    )
    return vec * factor
