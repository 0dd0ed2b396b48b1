"""The :class:`Motion` object: one whole-body SMPL-X motion in the MC-Bench layout.

A motion is a ``(F, 322)`` float32 tensor (see :mod:`motioncraft.motion.layout`), its frame rate,
a ``(322,)`` mask of which values are real data (the rest is neutral fill that losses and face
metrics must ignore) and a small dict of plain metadata (gender, source, model, ...).
"""

from __future__ import annotations

import math
import operator
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import torch

from motioncraft.motion import layout
from motioncraft.motion.resample import resample_motion

MetaValue = str | float | int


@dataclass(frozen=True, eq=False, repr=False)
class Motion:
    """A whole-body motion: ``data`` ``(F, 322)`` float32, ``fps``, ``present`` ``(322,)`` bool, ``meta``.

    Construction validates everything and raises ``ValueError`` on a programmer error (loaders turn
    that into :class:`~motioncraft.errors.InputFileError` naming the file). ``present`` defaults to
    all-present; build partial masks with :func:`motioncraft.motion.layout.dim_mask`.

    The fields cannot be reassigned; methods return new motions. The slot accessors
    (:attr:`pose_body`, :attr:`trans`, ...) are *views* of ``data``: writing into them edits the motion.
    """

    data: torch.Tensor
    fps: float = layout.FPS
    present: torch.Tensor | None = None
    meta: dict[str, MetaValue] = field(default_factory=dict)

    def __post_init__(self) -> None:
        data = self.data
        if not isinstance(data, torch.Tensor):
            raise ValueError(f"Motion.data must be a torch.Tensor, got {type(data).__name__}")
        if data.ndim != 2 or data.shape[1] != layout.FRAME_DIM:
            raise ValueError(f"Motion.data must have shape (F, {layout.FRAME_DIM}), got {tuple(data.shape)}")
        if data.shape[0] == 0:
            raise ValueError("Motion.data has 0 frames; a motion needs at least one")
        if data.dtype != torch.float32:
            raise ValueError(f"Motion.data must be float32, got {data.dtype} (convert with .float())")
        bad = ~torch.isfinite(data)
        if bool(bad.any()):
            frame, dim = (int(v) for v in bad.nonzero()[0])
            raise ValueError(f"Motion.data has a non-finite value at frame {frame} in {_slot_of(dim)!r} (dim {dim})")
        try:
            fps = float(self.fps)
        except (TypeError, ValueError):
            fps = math.nan
        if isinstance(self.fps, bool) or not math.isfinite(fps) or fps <= 0:
            raise ValueError(f"Motion.fps must be a positive finite number, got {self.fps!r}")
        object.__setattr__(self, "fps", fps)

        present = self.present
        if present is None:
            present = torch.ones(layout.FRAME_DIM, dtype=torch.bool, device=data.device)
        if not isinstance(present, torch.Tensor) or present.dtype != torch.bool or present.shape != (layout.FRAME_DIM,):
            got = (present.dtype, tuple(present.shape)) if isinstance(present, torch.Tensor) else type(present).__name__
            raise ValueError(f"Motion.present must be a bool tensor of shape ({layout.FRAME_DIM},), got {got}")
        object.__setattr__(self, "present", present.to(data.device))

        if not isinstance(self.meta, Mapping):
            raise ValueError(f"Motion.meta must be a dict, got {type(self.meta).__name__}")
        for key, value in self.meta.items():
            if not isinstance(key, str) or isinstance(value, bool) or not isinstance(value, str | int | float):
                raise ValueError(f"Motion.meta must map str to str/int/float; got {key!r}: {value!r}")
        object.__setattr__(self, "meta", dict(self.meta))

    # ----------------------------------------------------------------- size
    @property
    def num_frames(self) -> int:
        return int(self.data.shape[0])

    def __len__(self) -> int:
        return self.num_frames

    @property
    def seconds(self) -> float:
        """Duration ``num_frames / fps`` (each frame lasts ``1 / fps``)."""
        return self.num_frames / self.fps

    @property
    def device(self) -> torch.device:
        return self.data.device

    # ----------------------------------------------------------------- slots (views of data)
    def slot(self, name: str) -> torch.Tensor:
        """The flat ``(F, n)`` view of storage slot ``name`` (a ``layout.SLICES`` key)."""
        try:
            return self.data[:, layout.SLICES[name]]
        except KeyError:
            raise KeyError(f"unknown slot {name!r}; expected one of {', '.join(layout.SLICES)}") from None

    @property
    def root_orient(self) -> torch.Tensor:
        """Pelvis orientation, axis-angle ``(F, 3)``."""
        return self.slot("root_orient")

    @property
    def pose_body(self) -> torch.Tensor:
        """SMPL-X body joints 1..21, axis-angle per joint ``(F, 21, 3)``."""
        return self.slot("pose_body").unflatten(-1, (layout.NUM_BODY_JOINTS, 3))

    @property
    def pose_hand(self) -> torch.Tensor:
        """30 finger joints (SMPL-X 25..54, left hand first), axis-angle per joint ``(F, 30, 3)``."""
        return self.slot("pose_hand").unflatten(-1, (2 * layout.NUM_HAND_JOINTS, 3))

    @property
    def pose_jaw(self) -> torch.Tensor:
        """Jaw, axis-angle ``(F, 3)``."""
        return self.slot("pose_jaw")

    @property
    def face_expr(self) -> torch.Tensor:
        """FLAME expression coefficients ``(F, 50)``."""
        return self.slot("face_expr")

    @property
    def face_shape(self) -> torch.Tensor:
        """Face shape coefficients ``(F, 100)``."""
        return self.slot("face_shape")

    @property
    def trans(self) -> torch.Tensor:
        """Root translation in metres ``(F, 3)``."""
        return self.slot("trans")

    @property
    def betas(self) -> torch.Tensor:
        """Body shape, first 10 SMPL-X betas, per frame ``(F, 10)``."""
        return self.slot("betas")

    def is_present(self, name: str) -> bool:
        """Whether every value of slot or body part ``name`` is real data."""
        dims = layout.SLICES[name] if name in layout.SLICES else list(layout.part(name).dims)
        assert self.present is not None  # __post_init__ turns None into the all-present mask
        return bool(self.present[dims].all())

    @property
    def present_slots(self) -> tuple[str, ...]:
        """Names of the storage slots that are fully present."""
        return tuple(name for name in layout.SLICES if self.is_present(name))

    # ----------------------------------------------------------------- parts
    def parts(self) -> dict[str, torch.Tensor]:
        """Per body-part tensors ``(F, part.dim)`` keyed by part name (``global`` included)."""
        return layout.split_parts(self.data)

    @classmethod
    def from_parts(
        cls,
        parts: Mapping[str, torch.Tensor],
        fps: float = layout.FPS,
        present: torch.Tensor | None = None,
        meta: Mapping[str, MetaValue] | None = None,
    ) -> Motion:
        """Inverse of :meth:`parts`: every local part is needed, ``global`` is ignored."""
        return cls(layout.merge_parts(dict(parts)), fps, present, dict(meta or {}))

    # ----------------------------------------------------------------- transforms
    def _replace(self, data: torch.Tensor, fps: float | None = None) -> Motion:
        assert self.present is not None  # __post_init__ turns None into the all-present mask
        return Motion(data, self.fps if fps is None else fps, self.present.clone(), dict(self.meta))

    def resample(self, fps: float) -> Motion:
        """The motion at another frame rate (rotation slots by slerp); see :mod:`motioncraft.motion.resample`."""
        return self._replace(resample_motion(self.data, self.fps, fps), fps)

    def crop(self, start: int | None = None, stop: int | None = None) -> Motion:
        """Frames ``start:stop`` with Python slice semantics (negative indices count from the end).

        Use :meth:`crop_seconds` to crop by time. Raises ``ValueError`` if no frame is left.
        """
        bounds = [_frame_index(name, value) for name, value in (("start", start), ("stop", stop))]
        data = self.data[bounds[0] : bounds[1]]
        if data.shape[0] == 0:
            raise ValueError(f"crop({start}, {stop}) of a {self.num_frames}-frame motion leaves no frames")
        return self._replace(data.clone())

    def crop_seconds(self, start: float | None = None, stop: float | None = None) -> Motion:
        """Frames whose time ``k / fps`` lies in ``[start, stop)`` seconds (``None``: open end)."""
        if (start is not None and not start >= 0) or (stop is not None and not stop >= 0):
            raise ValueError(f"crop_seconds times must be >= 0, got start={start!r}, stop={stop!r}")
        first = None if start is None else _frame_at(start, self.fps)
        last = None if stop is None else _frame_at(stop, self.fps)
        return self.crop(first, last)

    def to(self, device: torch.device | str) -> Motion:
        """The same motion with ``data`` and ``present`` on ``device``."""
        assert self.present is not None  # __post_init__ turns None into the all-present mask
        return Motion(self.data.to(device), self.fps, self.present.to(device), dict(self.meta))

    def clone(self) -> Motion:
        return self._replace(self.data.clone())

    def neutralized(self) -> Motion:
        """The motion with every absent value (``present`` False) set to :data:`~motioncraft.motion.layout.NEUTRAL_VALUE`.

        Absent values are fill, not data; files are written from this form so that whatever a producer left
        there (e.g. a network's prediction for values its training data never had) never reaches them.
        """
        assert self.present is not None  # __post_init__ turns None into the all-present mask
        data = self.data.masked_fill(~self.present, layout.NEUTRAL_VALUE)
        return self._replace(data)

    # ----------------------------------------------------------------- files
    def save(self, path: str | Path, convention: str = "amass", *, overwrite: bool = False) -> Path:
        """Write an npz in ``convention`` atomically: ``"amass"`` (default, Z-up, no face), ``"beat2"`` (Y-up,
        with expressions) or ``"mc"`` (lossless native); see :mod:`motioncraft.motion.smplx_io`.

        The default is :data:`motioncraft.motion.smplx_io.DEFAULT_CONVENTION`, as in the CLI.
        """
        from motioncraft.motion.smplx_io import save_motion

        return save_motion(self, path, convention=convention, overwrite=overwrite)

    @classmethod
    def load(cls, path: str | Path, convention: str | None = None) -> Motion:
        """Read an npz; ``convention=None`` detects ``mc`` / ``beat2`` / ``amass`` from its keys."""
        from motioncraft.motion.smplx_io import load_motion

        return load_motion(path, convention=convention)

    # ----------------------------------------------------------------- notebooks
    def _repr_html_(self) -> str:
        """Jupyter's rich display: an interactive 3D view (orbit, play/pause, scrub); no network needed."""
        from motioncraft.motion.display import motion_viewer_html  # display.py imports this module

        title = f"{self.num_frames} frames, {self.seconds:.2f} s at {self.fps:g} fps"
        return motion_viewer_html(self, height=360, title=title)

    def __repr__(self) -> str:
        return (
            f"Motion(frames={self.num_frames}, fps={self.fps:g}, seconds={self.seconds:.2f}, "
            f"present={list(self.present_slots)}, meta={self.meta}, device={self.device})"
        )


def _frame_index(name: str, value: int | None) -> int | None:
    if value is None:
        return None
    try:
        if isinstance(value, bool):
            raise TypeError
        return operator.index(value)
    except TypeError:
        raise ValueError(
            f"crop {name} must be an int frame index (use crop_seconds for times), got {value!r}"
        ) from None


def _frame_at(seconds: float, fps: float) -> int:
    """First frame index whose time is >= ``seconds`` (tolerant of float round-off)."""
    return max(0, math.ceil(seconds * fps - 1e-6))


def _slot_of(dim: int) -> str:
    return next(name for name, s in layout.SLICES.items() if s.start <= dim < s.stop)
