"""SMPL-X motion npz files: AMASS and BEAT2 conventions, plus MotionCraft's lossless ``mc`` format.

Units everywhere: rotations are axis-angle in radians, ``trans`` is in metres, frame rates in frames per
second; betas and expressions are the body model's unitless PCA coefficients. Inside MotionCraft a motion
is in the SMPL-X model frame: **+Y up**, a body at rest faces +Z (:mod:`motioncraft.motion.world`).

Conventions:

- ``amass`` (**+Z up**, as AMASS and the SMPL-X tools that read it): ``poses`` ``(N, 165)`` [root 0:3,
  body 3:66, jaw 66:69, eyes 69:75, hands 75:165] or the split keys ``root_orient`` (N,3), ``pose_body``
  (N,63), ``pose_hand`` (N,90), ``pose_jaw`` (N,3), ``pose_eye`` (N,6); ``trans`` (N,3); ``betas``;
  ``mocap_frame_rate`` (legacy ``mocap_framerate``); ``gender`` as str or bytes. Reading turns the world
  from Z-up to our Y-up (``root_orient`` and ``trans`` change, :func:`motioncraft.motion.world.z_up_to_y_up`),
  writing turns it back, so a person standing upright is written with ``root_orient`` near
  ``(pi/2, 0, 0)`` and opens upright in AMASS viewers.
- ``beat2`` (**+Y up**, the SMPL-X model frame, as BEAT2's ``smplxflame_30`` files): ``poses`` (N,165),
  ``trans``, ``expressions`` (N,100), ``betas`` (300,), ``model`` ('smplx2020'), ``mocap_frame_rate``.
  Read and written without any change of axes.
- ``mc`` (**+Y up**, MotionCraft's own frame): ``motion`` (F,322) float32 exactly as in memory, ``fps``,
  ``present`` (322,) bool, ``meta`` (a JSON string).

:data:`DEFAULT_CONVENTION` (``amass``) is the default of :meth:`Motion.save <motioncraft.motion.Motion.save>`,
:func:`save_motion`, ``motioncraft generate --npz-convention`` and ``motioncraft export`` to ``.npz``: the
layout SMPL-X tools read. ``mc`` is the lossless choice; ``beat2`` keeps face expressions.

Decisions: only the first 10 betas are kept (MC-Bench stores 10; fewer are zero-padded, which is
exact for SMPL-X). Only the first 50 expression coefficients go into the expression slot (BEAT2's
100 are ordered by variance). Eyes are dropped. The face-shape slot is never
filled from SMPL-X files. A slot is marked present only when the file holds it: hands when the file
has them, face only with ``expressions``. Saving writes an extra ``motioncraft_present`` (322,) bool
key so that fill written for an absent slot (e.g. zero expressions in a BEAT2 file made from a
face-less motion) does not come back as data; other readers ignore the key. Absent values are always
written as the neutral 0 (:meth:`~motioncraft.motion.motion.Motion.neutralized`), whatever the motion held.

Every problem with a file raises :class:`~motioncraft.errors.InputFileError` naming the file; files
are opened with ``allow_pickle=False`` only.
"""

from __future__ import annotations

import json
import tokenize
import zipfile
import zlib
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
import torch

from motioncraft.errors import ConfigError, InputFileError
from motioncraft.io.atomic import atomic_path
from motioncraft.motion import layout
from motioncraft.motion.motion import Motion
from motioncraft.motion.world import Y_UP_TO_Z_UP, Z_UP_TO_Y_UP, rotate_world

#: Conventions :func:`load_motion` and :func:`save_motion` understand.
CONVENTIONS: tuple[str, ...] = ("mc", "amass", "beat2")
#: The convention written when none is named (API and CLI alike): the layout SMPL-X tools read.
DEFAULT_CONVENTION = "amass"
#: Conventions whose files are Z-up (the others are Y-up like MotionCraft).
Z_UP_CONVENTIONS: frozenset[str] = frozenset({"amass"})

SMPLX_POSE_DIM = 165
PRESENT_KEY = "motioncraft_present"
MC_FORMAT = "motioncraft-322"
MC_VERSION = 1
BEAT2_NUM_BETAS = 300
BEAT2_NUM_EXPRESSIONS = 100
_FPS_KEYS = ("mocap_frame_rate", "mocap_framerate")

#: Slices of the SMPL-X 165-value ``poses`` vector, mapped to MC-Bench slots (eyes 69:75 dropped).
_POSES_TO_SLOT: tuple[tuple[slice, str], ...] = (
    (slice(0, 3), "root_orient"),
    (slice(3, 66), "pose_body"),
    (slice(66, 69), "pose_jaw"),
    (slice(75, 165), "pose_hand"),
)
#: AMASS split keys: (file key, MC-Bench slot, width, required); ``pose_eye`` is ignored.
_SPLIT_KEYS: tuple[tuple[str, str, int, bool], ...] = (
    ("root_orient", "root_orient", 3, True),
    ("pose_body", "pose_body", 63, True),
    ("pose_hand", "pose_hand", 90, False),
    ("pose_jaw", "pose_jaw", 3, False),
)
#: Other body models whose ``poses`` width people hand us by mistake.
_KNOWN_POSE_WIDTHS = {
    72: "SMPL (72 values per frame: 24 joints)",
    156: "SMPL-H (156 values per frame: 52 joints, no jaw or eyes)",
}
#: Required keys per convention: each entry is a group of alternatives (any one satisfies it).
_REQUIRED: Mapping[str, tuple[tuple[str, ...], ...]] = {
    "amass": (("poses", "root_orient+pose_body"), ("trans",), _FPS_KEYS),
    "beat2": (("poses",), ("trans",), ("expressions",), _FPS_KEYS),
    "mc": (("motion",), ("fps",)),
}


# --------------------------------------------------------------------------- public API
def detect_convention(keys: set[str] | list[str] | tuple[str, ...]) -> str | None:
    """The convention an npz with these keys follows, or ``None`` if none matches."""
    keys = set(keys)
    if "motion" in keys:
        return "mc"
    if "expressions" in keys:
        return "beat2"
    if "poses" in keys or "root_orient" in keys:
        return "amass"
    return None


def load_motion(path: str | Path, *, convention: str | None = None) -> Motion:
    """Load an npz as a :class:`Motion`; ``convention=None`` detects it from the keys."""
    if convention is not None:
        _check_convention(convention)
    path = Path(path)
    with _NpzReader(path) as npz:
        conv = convention or detect_convention(npz.keys)
        if conv is None:
            raise InputFileError(
                f"not a recognised motion npz (keys: {_key_list(npz.keys)}); expected 'motion' (mc), "
                "'poses' + 'expressions' (BEAT2) or 'poses'/'root_orient' + 'trans' (AMASS SMPL-X)",
                path=path,
            )
        npz.require(conv)
        data, present, fps, meta = _READERS[conv](npz)
    try:
        return Motion(torch.from_numpy(data), fps, torch.from_numpy(present), meta)
    except ValueError as exc:
        raise InputFileError(str(exc), path=path) from None


def save_motion(
    motion: Motion, path: str | Path, *, convention: str = DEFAULT_CONVENTION, overwrite: bool = False
) -> Path:
    """Write ``motion`` as an npz in ``convention`` through an atomic rename; returns the path.

    ``amass`` and ``beat2`` are lossy where the convention has no room (face shape; face for AMASS;
    per-frame betas are averaged); ``mc`` keeps everything. ``amass`` files are written Z-up.
    """
    _check_convention(convention)
    arrays = _WRITERS[convention](motion.neutralized())  # absent values are written as the neutral 0
    path = Path(path)
    with atomic_path(path, overwrite=overwrite) as tmp, open(tmp, "wb") as fh:
        # the ignore: numpy's stub types **kwds beside allow_pickle: bool, so it cannot take a dict of arrays
        np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]
    return path


# --------------------------------------------------------------------------- reading
class _NpzReader:
    """An npz opened without pickle support, whose every failure is an :class:`InputFileError`."""

    def __init__(self, path: Path):
        self.path = path
        if not path.exists():
            raise InputFileError("does not exist", path=path)
        if path.is_dir():
            raise InputFileError("is a directory, expected an .npz file", path=path)
        try:
            with open(path, "rb") as fh:
                magic = fh.read(6)
        except OSError as exc:
            raise InputFileError(f"cannot be read ({exc.strerror or exc})", path=path) from None
        if magic.startswith(b"\x93NUMPY"):
            raise InputFileError("is a single .npy array, expected an .npz archive of named arrays", path=path)
        if not magic.startswith(b"PK"):
            raise InputFileError("is not an .npz archive (no zip signature; is it a text or other file?)", path=path)
        try:
            self._npz = np.load(path, allow_pickle=False)
        # NotImplementedError: zipfile's answer to a zip version or compression method it does not support
        except (zipfile.BadZipFile, EOFError, OSError, ValueError, NotImplementedError) as exc:
            raise InputFileError(f"is truncated or corrupt, not a readable .npz archive ({exc})", path=path) from None
        self.keys: set[str] = set(self._npz.files)

    def __enter__(self) -> _NpzReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self._npz.close()

    def fail(self, message: str) -> InputFileError:
        return InputFileError(message, path=self.path)

    def require(self, convention: str) -> None:
        missing = [group for group in _REQUIRED[convention] if not any(self._has(alt) for alt in group)]
        if missing:
            wanted = ", ".join(" or ".join(_quote_keys(alt) for alt in group) for group in missing)
            raise self.fail(
                f"missing key(s) {wanted} expected in the {convention} convention (file has: {_key_list(self.keys)})"
            )

    def _has(self, alternative: str) -> bool:
        return all(k in self.keys for k in alternative.split("+"))

    def get(self, key: str) -> np.ndarray:
        try:
            return self._npz[key]
        except ValueError as exc:
            if "pickle" in str(exc).lower() or "object" in str(exc).lower():
                raise self.fail(f"key {key!r} contains a pickled object array; refusing to unpickle") from None
            raise self.fail(f"key {key!r} is corrupt ({exc})") from None
        except (zipfile.BadZipFile, zlib.error, EOFError, OSError, MemoryError, NotImplementedError) as exc:
            raise self.fail(f"is truncated or corrupt: key {key!r} cannot be read ({exc})") from None
        except (SyntaxError, tokenize.TokenError):
            # numpy parses each .npy header with tokenize/ast; a damaged header fails there
            raise self.fail(f"is corrupt: the header of key {key!r} is not a valid .npy header") from None

    def numeric(self, key: str) -> np.ndarray:
        arr = self.get(key)
        if arr.dtype.kind not in "fiu":
            raise self.fail(f"key {key!r} must hold numbers, got dtype {arr.dtype}")
        return arr

    def frames(self, key: str, width: int | None = None) -> np.ndarray:
        """A per-frame ``(N, width)`` numeric array (``width=None``: any width >= 1)."""
        arr = self.numeric(key)
        if arr.ndim != 2:
            raise self.fail(f"key {key!r} must be 2-D (frames, values), got shape {arr.shape}")
        if width is not None and arr.shape[1] != width:
            raise self.fail(f"key {key!r} has {arr.shape[1]} values per frame, expected {width}")
        if arr.shape[1] == 0:
            raise self.fail(f"key {key!r} has 0 values per frame")
        return arr

    def scalar(self, key: str, what: str = "frame rate") -> float:
        arr = self.numeric(key)
        if arr.size != 1:
            raise self.fail(f"key {key!r} must be a single number, got shape {arr.shape}")
        value = float(arr.reshape(()))
        if not np.isfinite(value) or value <= 0:
            raise self.fail(f"key {key!r} must be a positive {what}, got {value}")
        return value

    def text(self, key: str) -> str:
        arr = self.get(key)
        value = arr.reshape(()).item() if arr.size == 1 else None
        if isinstance(value, bytes):
            try:
                value = value.decode("utf-8")
            except UnicodeDecodeError:
                raise self.fail(f"key {key!r} is not valid UTF-8 text") from None
        if not isinstance(value, str):
            raise self.fail(f"key {key!r} must be a string, got dtype {arr.dtype} shape {arr.shape}")
        return value.strip()

    def fps(self) -> float:
        return self.scalar(next(k for k in _FPS_KEYS if k in self.keys))

    def present_hint(self) -> np.ndarray | None:
        if PRESENT_KEY not in self.keys:
            return None
        arr = self.get(PRESENT_KEY)
        if arr.dtype != np.bool_ or arr.shape != (layout.FRAME_DIM,):
            raise self.fail(
                f"key {PRESENT_KEY!r} must be a ({layout.FRAME_DIM},) bool array, got {arr.dtype} {arr.shape}"
            )
        return arr


_Read = tuple[np.ndarray, np.ndarray, float, dict[str, str | float | int]]


def _read_smplx(npz: _NpzReader, convention: str) -> _Read:
    per_frame: dict[str, np.ndarray] = {}  # file key -> (N, w) array
    placed: list[tuple[str, np.ndarray]] = []  # (slot, values)
    if "poses" in npz.keys:
        poses = npz.numeric("poses")
        if poses.ndim != 2:
            raise npz.fail(f"key 'poses' must be 2-D (frames, {SMPLX_POSE_DIM}), got shape {poses.shape}")
        width = poses.shape[1]
        if width != SMPLX_POSE_DIM:
            known = _KNOWN_POSE_WIDTHS.get(width)
            what = f"looks like {known}" if known else f"has {width} values per frame"
            raise npz.fail(f"key 'poses' {what}; expected SMPL-X {SMPLX_POSE_DIM} values per frame")
        per_frame["poses"] = poses
        placed += [(slot, poses[:, src]) for src, slot in _POSES_TO_SLOT]
    else:
        for key, slot, width, required in _SPLIT_KEYS:
            if required or key in npz.keys:
                per_frame[key] = npz.frames(key, width)
                placed.append((slot, per_frame[key]))

    per_frame["trans"] = npz.frames("trans", 3)
    placed.append(("trans", per_frame["trans"]))
    if "expressions" in npz.keys:
        expr = npz.frames("expressions")
        per_frame["expressions"] = expr
        placed.append(("face_expr", _fit_width(expr, layout.NUM_EXPRESSION)))

    num_frames = _common_length(npz, per_frame)
    for key, arr in per_frame.items():
        _check_finite(npz, key, arr)

    if "betas" in npz.keys:
        betas = _read_betas(npz, num_frames)
        placed.append(("betas", np.broadcast_to(betas, (num_frames, layout.NUM_BETAS))))

    data = np.zeros((num_frames, layout.FRAME_DIM), dtype=np.float64)
    present = np.zeros(layout.FRAME_DIM, dtype=bool)
    for slot, values in placed:
        data[:, layout.SLICES[slot]] = values
        present[layout.SLICES[slot]] = True
    if convention in Z_UP_CONVENTIONS:
        data = rotate_world(torch.from_numpy(data), Z_UP_TO_Y_UP).numpy()
    if np.abs(data).max() > np.finfo(np.float32).max:
        raise npz.fail("holds values too large for float32")
    data = data.astype(np.float32)
    hint = npz.present_hint()
    if hint is not None:
        present &= hint

    meta: dict[str, str | float | int] = {"source": convention}
    for meta_key, file_key in (("gender", "gender"), ("model", "model"), ("model", "surface_model_type")):
        if file_key in npz.keys and meta_key not in meta:
            meta[meta_key] = npz.text(file_key)
    return data, present, npz.fps(), meta


def _read_betas(npz: _NpzReader, num_frames: int) -> np.ndarray:
    """Betas as ``(1, 10)`` or ``(N, 10)``: first 10 values, zero-padded when the file has fewer."""
    betas = npz.numeric("betas")
    if betas.ndim == 1:
        betas = betas[None]
    if betas.ndim != 2 or betas.shape[0] not in (1, num_frames) or betas.shape[1] == 0:
        raise npz.fail(f"key 'betas' must have shape (B,), (1, B) or ({num_frames}, B), got {npz.get('betas').shape}")
    _check_finite(npz, "betas", betas)
    return _fit_width(betas, layout.NUM_BETAS)


def _fit_width(arr: np.ndarray, width: int) -> np.ndarray:
    """The first ``width`` columns of ``arr``, zero-padded on the right if it has fewer."""
    out = np.zeros((arr.shape[0], width), dtype=np.float64)
    n = min(width, arr.shape[1])
    out[:, :n] = arr[:, :n]
    return out


def _common_length(npz: _NpzReader, per_frame: Mapping[str, np.ndarray]) -> int:
    (first, ref), *rest = per_frame.items()
    for key, arr in rest:
        if arr.shape[0] != ref.shape[0]:
            raise npz.fail(f"key {key!r} has {arr.shape[0]} frames but {first!r} has {ref.shape[0]}")
    if ref.shape[0] == 0:
        raise npz.fail(f"has 0 frames (key {first!r} is empty)")
    return int(ref.shape[0])


def _check_finite(npz: _NpzReader, key: str, arr: np.ndarray) -> None:
    flat = arr.reshape(arr.shape[0], -1)
    bad = ~np.isfinite(flat)
    rows = np.flatnonzero(bad.any(axis=1))
    if rows.size:
        value = flat[rows[0]][bad[rows[0]]][0]
        raise npz.fail(f"key {key!r} has a non-finite value ({value}) at frame {rows[0]} ({rows.size} bad frame(s))")


def _read_mc(npz: _NpzReader) -> _Read:
    motion = npz.frames("motion", layout.FRAME_DIM)
    if motion.shape[0] == 0:
        raise npz.fail("has 0 frames (key 'motion' is empty)")
    _check_finite(npz, "motion", motion)
    if motion.size and np.abs(motion).max() > np.finfo(np.float32).max:
        raise npz.fail("key 'motion' has values too large for float32")
    data = motion.astype(np.float32)
    if "format_version" in npz.keys and npz.scalar("format_version", "version number") > MC_VERSION:
        raise npz.fail(f"was written by a newer MotionCraft (mc format version > {MC_VERSION}); upgrade to read it")
    present = np.ones(layout.FRAME_DIM, dtype=bool)
    if "present" in npz.keys:
        present = npz.get("present")
        if present.dtype != np.bool_ or present.shape != (layout.FRAME_DIM,):
            raise npz.fail(
                f"key 'present' must be a ({layout.FRAME_DIM},) bool array, got {present.dtype} {present.shape}"
            )
    meta: dict[str, str | float | int] = {}
    if "meta" in npz.keys:
        try:
            meta = json.loads(npz.text("meta"))
        except json.JSONDecodeError as exc:
            raise npz.fail(f"key 'meta' is not valid JSON ({exc.msg})") from None
        if not isinstance(meta, dict) or not all(
            isinstance(v, str | int | float) and not isinstance(v, bool) for v in meta.values()
        ):
            raise npz.fail("key 'meta' must be a JSON object of strings and numbers")
    return data, present.copy(), npz.scalar("fps"), meta


_READERS: Mapping[str, Callable[[_NpzReader], _Read]] = {
    "mc": _read_mc,
    "amass": lambda npz: _read_smplx(npz, "amass"),
    "beat2": lambda npz: _read_smplx(npz, "beat2"),
}


# --------------------------------------------------------------------------- writing
def _slot(motion: Motion, name: str) -> np.ndarray:
    return motion.slot(name).detach().cpu().numpy()


def _smplx_poses(data: np.ndarray) -> np.ndarray:
    """The SMPL-X ``(F, 165)`` poses of ``(F, 322)`` values (eyes zero), in ``data``'s dtype."""
    poses = np.zeros((data.shape[0], SMPLX_POSE_DIM), dtype=data.dtype)
    for src, slot in _POSES_TO_SLOT:
        poses[:, src] = data[:, layout.SLICES[slot]]
    return poses


def _common_arrays(motion: Motion, data: np.ndarray) -> dict[str, np.ndarray | np.generic]:
    assert motion.present is not None  # Motion.__post_init__ turns None into the all-present mask
    return {
        "trans": data[:, layout.SLICES["trans"]].astype(np.float64),
        "gender": np.str_(str(motion.meta.get("gender", "neutral"))),
        PRESENT_KEY: motion.present.detach().cpu().numpy(),
    }


def _mean_betas(motion: Motion) -> np.ndarray:
    return _slot(motion, "betas").astype(np.float64).mean(axis=0)


def _amass_arrays(motion: Motion) -> dict[str, np.ndarray | np.generic]:
    # Z-up, in float64; the pelvis the root turns about is that of the betas the file stores (their mean),
    # so that reading the file back turns it about the same point
    data = motion.data.detach().cpu().to(torch.float64).clone()
    data[:, layout.SLICES["betas"]] = torch.from_numpy(_mean_betas(motion))
    z_up = rotate_world(data, Y_UP_TO_Z_UP).numpy()
    poses = _smplx_poses(z_up)
    return {
        "poses": poses,
        "root_orient": poses[:, 0:3],
        "pose_body": poses[:, 3:66],
        "pose_jaw": poses[:, 66:69],
        "pose_eye": poses[:, 69:75],
        "pose_hand": poses[:, 75:165],
        "betas": _mean_betas(motion),
        "num_betas": np.int64(layout.NUM_BETAS),
        "mocap_frame_rate": np.float64(motion.fps),
        "surface_model_type": np.str_("smplx"),
        **_common_arrays(motion, z_up),
    }


def _beat2_arrays(motion: Motion) -> dict[str, np.ndarray | np.generic]:
    data = motion.data.detach().cpu().numpy()
    betas = np.zeros(BEAT2_NUM_BETAS, dtype=np.float32)
    betas[: layout.NUM_BETAS] = _mean_betas(motion)
    expressions = np.zeros((motion.num_frames, BEAT2_NUM_EXPRESSIONS), dtype=np.float64)
    expressions[:, : layout.NUM_EXPRESSION] = _slot(motion, "face_expr")
    fps = np.int32(motion.fps) if float(motion.fps).is_integer() else np.float64(motion.fps)
    return {
        "poses": _smplx_poses(data),
        "expressions": expressions,
        "betas": betas,
        "model": np.str_("smplx2020"),
        "mocap_frame_rate": fps,
        **_common_arrays(motion, data),
    }


def _mc_arrays(motion: Motion) -> dict[str, np.ndarray | np.generic]:
    assert motion.present is not None  # Motion.__post_init__ turns None into the all-present mask
    return {
        "motion": motion.data.detach().cpu().numpy(),
        "fps": np.float64(motion.fps),
        "present": motion.present.detach().cpu().numpy(),
        "meta": np.str_(json.dumps(motion.meta, sort_keys=True)),
        "format": np.str_(MC_FORMAT),
        "format_version": np.int64(MC_VERSION),
    }


_WRITERS: Mapping[str, Callable[[Motion], dict[str, np.ndarray | np.generic]]] = {
    "mc": _mc_arrays,
    "amass": _amass_arrays,
    "beat2": _beat2_arrays,
}


def _check_convention(convention: str) -> None:
    if convention not in CONVENTIONS:
        raise ConfigError(f"unknown motion file convention {convention!r}; expected one of {', '.join(CONVENTIONS)}")


def _quote_keys(alternative: str) -> str:
    return " + ".join(repr(k) for k in alternative.split("+"))


def _key_list(keys: set[str]) -> str:
    return ", ".join(sorted(keys)) or "none"
