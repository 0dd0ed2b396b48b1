"""Rotation conversions in torch, batched over any leading dimensions.

Conventions, stated once for the whole library:

* **Axis-angle** (rotation vector): ``(..., 3)``, direction = axis, norm = angle in radians. Outputs
  have angle in ``[0, pi]`` (shortest arc). SMPL-X and the MC-Bench layout store this.
* **Rotation matrix**: ``(..., 3, 3)``, acting on column vectors (``x' = R @ x``).
* **Quaternion**: ``(..., 4)``. roma (and therefore this module by default) uses **xyzw** (scalar
  last). Pass ``scalar_first=True`` to read/write **wxyz** (PyTorch3D, Blender, glTF order).
* **6D** (Zhou et al., CVPR 2019): two of the three basis vectors of ``R``; which two is a convention,
  so every 6D function takes an explicit ``convention: Rot6D``:

  - ``"columns"``: the first two **columns** of ``R`` concatenated,
    ``(R[0,0], R[1,0], R[2,0], R[0,1], R[1,1], R[2,1])``. This is what Zhou et al.'s reference code
    decodes (Gram-Schmidt result stacked as columns).
  - ``"rows"``: the first two **rows** of ``R`` concatenated,
    ``(R[0,0], R[0,1], R[0,2], R[1,0], R[1,1], R[1,2])``. This is PyTorch3D's
    ``matrix_to_rotation_6d`` (``matrix[..., :2, :]``) and ``rotation_6d_to_matrix`` (Gram-Schmidt
    result stacked with ``dim=-2``, i.e. as rows); FineDance's motion files use it.

  ``rows`` of ``R`` equal ``columns`` of ``R.T``, so mixing them up silently yields the inverse
  rotation. Note that flattening ``R[..., :, :2]`` row-major (interleaving the two columns) is a third
  layout that neither name denotes. Decoding uses Gram-Schmidt (roma's ``special_gramschmidt``):
  first vector normalised, second made orthogonal to it and normalised, third = first x second.

Numerics: the conversions go through roma, which uses a first-order expansion for tiny angles, Markley's
method for matrix -> quaternion and ``atan2`` for quaternion -> axis-angle, so angles near 0 and near pi are
stable (see the tests). At exactly pi the axis sign is arbitrary (both describe the same rotation).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal, get_args

import torch
from torch import Tensor

from motioncraft.errors import ConfigError


class _LazyRoma:
    """``roma``, imported on first use: it imports ``torch._dynamo`` (≈ 1.3 s on a 2-core CPU), which
    commands that only need the module's functions defined (``generate`` writing npz) should not pay."""

    def __getattr__(self, name: str) -> Any:
        import roma as module

        return getattr(module, name)


roma = _LazyRoma()

Rot6D = Literal["columns", "rows"]
ROT6D_CONVENTIONS: tuple[str, ...] = get_args(Rot6D)

__all__ = [
    "ROT6D_CONVENTIONS",
    "Rot6D",
    "axis_angle_to_matrix",
    "axis_angle_to_quaternion",
    "axis_angle_to_rot6d",
    "compose_axis_angle",
    "matrix_to_axis_angle",
    "matrix_to_quaternion",
    "matrix_to_rot6d",
    "nearest_rotation",
    "quaternion_to_axis_angle",
    "quaternion_to_matrix",
    "rot6d_to_axis_angle",
    "rot6d_to_matrix",
    "slerp_axis_angle",
    "wxyz_to_xyzw",
    "xyzw_to_wxyz",
]


def xyzw_to_wxyz(quat: Tensor) -> Tensor:
    """Reorder quaternions from scalar-last (roma) to scalar-first. Uses ``roma.quat_xyzw_to_wxyz``."""
    return roma.quat_xyzw_to_wxyz(quat)


def wxyz_to_xyzw(quat: Tensor) -> Tensor:
    """Reorder quaternions from scalar-first to scalar-last (roma). Uses ``roma.quat_wxyz_to_xyzw``."""
    return roma.quat_wxyz_to_xyzw(quat)


def _to_xyzw(quat: Tensor, scalar_first: bool) -> Tensor:
    return wxyz_to_xyzw(quat) if scalar_first else quat


def _from_xyzw(quat: Tensor, scalar_first: bool) -> Tensor:
    return xyzw_to_wxyz(quat) if scalar_first else quat


def axis_angle_to_matrix(axis_angle: Tensor) -> Tensor:
    """``(..., 3)`` axis-angle -> ``(..., 3, 3)`` rotation matrix (``roma.rotvec_to_rotmat``, Rodrigues)."""
    return roma.rotvec_to_rotmat(axis_angle)


def matrix_to_axis_angle(matrix: Tensor) -> Tensor:
    """``(..., 3, 3)`` rotation matrix -> ``(..., 3)`` axis-angle, angle in [0, pi] (``roma.rotmat_to_rotvec``)."""
    return roma.rotmat_to_rotvec(matrix)


def nearest_rotation(matrix: Tensor) -> Tensor:
    """``(..., 3, 3)`` matrices -> the nearest rotation matrices in the Frobenius norm (``roma.special_procrustes``,
    an SVD with the determinant's sign fixed): how a weighted sum of rotation matrices is brought back to SO(3)."""
    return roma.special_procrustes(matrix)


def axis_angle_to_quaternion(axis_angle: Tensor, *, scalar_first: bool = False) -> Tensor:
    """``(..., 3)`` axis-angle -> ``(..., 4)`` unit quaternion, xyzw unless ``scalar_first`` (``roma.rotvec_to_unitquat``)."""
    return _from_xyzw(roma.rotvec_to_unitquat(axis_angle), scalar_first)


def quaternion_to_axis_angle(quat: Tensor, *, scalar_first: bool = False) -> Tensor:
    """``(..., 4)`` quaternion (normalised here) -> ``(..., 3)`` shortest-arc axis-angle (``roma.unitquat_to_rotvec``)."""
    return roma.unitquat_to_rotvec(roma.quat_normalize(_to_xyzw(quat, scalar_first)), shortest_arc=True)


def matrix_to_quaternion(matrix: Tensor, *, scalar_first: bool = False) -> Tensor:
    """``(..., 3, 3)`` -> ``(..., 4)`` unit quaternion, xyzw unless ``scalar_first`` (``roma.rotmat_to_unitquat``).

    The sign is whatever Markley's method yields; ``q`` and ``-q`` are the same rotation.
    """
    return _from_xyzw(roma.rotmat_to_unitquat(matrix), scalar_first)


def quaternion_to_matrix(quat: Tensor, *, scalar_first: bool = False) -> Tensor:
    """``(..., 4)`` quaternion (normalised here) -> ``(..., 3, 3)`` (``roma.unitquat_to_rotmat``)."""
    return roma.unitquat_to_rotmat(roma.quat_normalize(_to_xyzw(quat, scalar_first)))


def _columns_to_6d(matrix: Tensor) -> Tensor:
    return matrix[..., :, :2].transpose(-1, -2).reshape(*matrix.shape[:-2], 6)


def _rows_to_6d(matrix: Tensor) -> Tensor:
    return matrix[..., :2, :].reshape(*matrix.shape[:-2], 6)


def _columns_from_6d(rot6d: Tensor, eps: float) -> Tensor:
    return roma.special_gramschmidt(torch.stack((rot6d[..., :3], rot6d[..., 3:]), dim=-1), epsilon=eps)


def _rows_from_6d(rot6d: Tensor, eps: float) -> Tensor:
    return _columns_from_6d(rot6d, eps).transpose(-1, -2)


_TO_6D: dict[str, Callable[[Tensor], Tensor]] = {"columns": _columns_to_6d, "rows": _rows_to_6d}
_FROM_6D: dict[str, Callable[[Tensor, float], Tensor]] = {"columns": _columns_from_6d, "rows": _rows_from_6d}


def _lookup(table: dict, convention: str):
    try:
        return table[convention]
    except KeyError:
        raise ConfigError(
            f"unknown 6D rotation convention {convention!r}; expected one of {', '.join(ROT6D_CONVENTIONS)}"
        ) from None


def matrix_to_rot6d(matrix: Tensor, *, convention: Rot6D) -> Tensor:
    """``(..., 3, 3)`` -> ``(..., 6)``: the first two columns or rows of ``R`` (see module docstring)."""
    return _lookup(_TO_6D, convention)(matrix)


def rot6d_to_matrix(rot6d: Tensor, *, convention: Rot6D, eps: float = 1e-8) -> Tensor:
    """``(..., 6)`` -> ``(..., 3, 3)`` rotation by Gram-Schmidt (``roma.special_gramschmidt``).

    Any 6D vector with two non-parallel halves maps to a rotation (network outputs need not be
    orthonormal); ``eps`` guards the normalisations against zero vectors.
    """
    if rot6d.shape[-1] != 6:
        raise ValueError(f"expected a (..., 6) tensor of 6D rotations, got {tuple(rot6d.shape)}")
    return _lookup(_FROM_6D, convention)(rot6d, eps)


def axis_angle_to_rot6d(axis_angle: Tensor, *, convention: Rot6D) -> Tensor:
    """``(..., 3)`` axis-angle -> ``(..., 6)`` in the named 6D convention."""
    return matrix_to_rot6d(axis_angle_to_matrix(axis_angle), convention=convention)


def rot6d_to_axis_angle(rot6d: Tensor, *, convention: Rot6D, eps: float = 1e-8) -> Tensor:
    """``(..., 6)`` in the named 6D convention -> ``(..., 3)`` axis-angle."""
    return matrix_to_axis_angle(rot6d_to_matrix(rot6d, convention=convention, eps=eps))


def compose_axis_angle(*rotations: Tensor) -> Tensor:
    """Axis-angle of ``R(r0) @ R(r1) @ ...`` (apply the last first), via quaternions (``roma.quat_composition``).

    With one argument it is returned as shortest-arc axis-angle. Inputs broadcast against each other.
    """
    if not rotations:
        raise ValueError("compose_axis_angle needs at least one rotation")
    quats = [roma.rotvec_to_unitquat(r) for r in rotations]
    quat = quats[0] if len(quats) == 1 else roma.quat_composition(quats, normalize=True)
    return roma.unitquat_to_rotvec(quat, shortest_arc=True)


def slerp_axis_angle(a: Tensor, b: Tensor, w: Tensor | float) -> Tensor:
    """Spherical interpolation from rotation ``a`` (``w=0``) to ``b`` (``w=1``) along the shortest path.

    ``a``, ``b``: ``(..., 3)`` axis-angle; ``w`` a float or a tensor broadcastable to ``a.shape[:-1]``
    (element-wise, unlike ``roma.rotvec_slerp`` which adds a leading steps dimension). Computed as
    ``a * exp(w * log(a^-1 b))`` with the relative rotation taken on its shortest arc, so the
    interpolation never goes the long way round even when ``a`` and ``b`` are stored with angles > pi.
    """
    qa = roma.rotvec_to_unitquat(a)
    qb = roma.rotvec_to_unitquat(b)
    relative = roma.unitquat_to_rotvec(roma.quat_product(roma.quat_conjugation(qa), qb), shortest_arc=True)
    w = torch.as_tensor(w, dtype=relative.dtype, device=relative.device)
    step = roma.rotvec_to_unitquat(w[..., None] * relative)
    return roma.unitquat_to_rotvec(roma.quat_product(qa, step), shortest_arc=True)
