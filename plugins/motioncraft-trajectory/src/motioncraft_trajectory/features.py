"""Path features for generation: a requested root path -> ``(T, 4)`` ``(x, z, sin yaw, cos yaw)`` at 30 Hz.

Input, in the character's starting frame (it stands at the origin facing +Z; x, z in metres):

* a ``.csv`` file with a header line naming its columns: ``seconds,x,z`` or ``seconds,x,z,yaw`` (yaw in
  radians about +Y, 0 facing +Z), or ``frame,x,z[,yaw]`` (frames at 30 fps). Samples need not be regular:
  the path is interpolated linearly to 30 Hz from time 0 to the last sample (held before the first);
* a ``.npy`` file or an array ``(N, 2)`` (x, z) or ``(N, 3)`` (x, z, yaw) sampled at ``sample_rate`` Hz
  (default 30), resampled the same way.

Without yaw the heading is the path's direction of travel (walking forward along it), held where the path
stands still, and facing +Z until it first moves.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from motioncraft.errors import InputFileError
from motioncraft_trajectory.spec import FEATURE_RATE

#: file types :func:`extract_features` reads
SUFFIXES = (".csv", ".npy")
#: the time column names of a CSV path and what one unit is in seconds
_TIME_COLUMNS = {"seconds": 1.0, "frame": 1.0 / FEATURE_RATE}
#: a path moving less than this (m) between frames keeps its heading (direction of travel is undefined)
_STILL = 1e-3


def extract_features(source: str | Path | np.ndarray, sample_rate: float | None = None) -> np.ndarray:
    """Features ``(T, 4)`` float32 at 30 Hz from a path file or array (see the module docstring)."""
    path = Path(source) if isinstance(source, str | Path) else None

    def bad(message: str) -> InputFileError:
        return InputFileError(message, path=path)

    if path is not None and path.suffix.lower() == ".csv":
        times, values = _read_csv(path)
        frames = round(float(times[-1]) * FEATURE_RATE) + 1  # up to the last sample's time
    else:
        samples = _read_npy(path) if path is not None else np.asarray(source)
        rate = FEATURE_RATE if sample_rate is None else sample_rate
        if isinstance(rate, bool) or not isinstance(rate, int | float) or not rate > 0:
            raise bad(f"sample_rate must be a positive number of samples per second, got {rate!r}")
        if samples.dtype.kind not in "fiu" or samples.ndim != 2 or samples.shape[1] not in (2, 3) or not len(samples):
            raise bad(
                f"a path array must be numeric (N, 2) x, z or (N, 3) x, z, yaw; got {samples.dtype} {samples.shape}"
            )
        values = samples.astype(np.float64)
        times = np.arange(len(values)) / float(rate)
        frames = max(1, round(len(values) * FEATURE_RATE / float(rate)))  # N samples span N / rate seconds
    if not np.isfinite(values).all() or not np.isfinite(times).all():
        raise bad("the path contains NaN or infinite values")
    if np.any(np.diff(times) <= 0):
        raise bad("the path's times must increase from one row to the next")
    if times[0] < 0:
        raise bad(f"the path starts at a negative time ({times[0]:g} s)")
    t = np.arange(frames) / FEATURE_RATE
    x, z = (np.interp(t, times, values[:, i]) for i in (0, 1))
    yaw = np.interp(t, times, np.unwrap(values[:, 2])) if values.shape[1] == 3 else travel_heading(x, z)
    return np.stack([x, z, np.sin(yaw), np.cos(yaw)], axis=-1).astype(np.float32)


def travel_heading(x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Yaw ``(T,)`` of the direction of travel along ``x``, ``z`` (0 facing +Z), held where the path stands still."""
    step = np.stack([np.diff(x, append=x[-1:]), np.diff(z, append=z[-1:])], axis=-1)
    if len(x) > 1:
        step[-1] = step[-2]
    moving = np.linalg.norm(step, axis=-1) > _STILL
    yaw = np.zeros(len(x))
    current = 0.0
    for f in range(len(x)):
        if moving[f]:
            current = float(np.arctan2(step[f, 0], step[f, 1]))
        yaw[f] = current
    return np.unwrap(yaw)


def _read_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    if not path.is_file():
        raise InputFileError("file not found", path=path)
    try:
        with path.open(encoding="utf-8") as f:
            header = [c.strip().lower() for c in f.readline().split(",")]
        data = np.loadtxt(path, delimiter=",", ndmin=2, skiprows=1)
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise InputFileError(f"cannot be read as a numeric CSV path ({exc})", path=path) from None
    if header[:1] not in ([c] for c in _TIME_COLUMNS) or header[1:3] != ["x", "z"] or header[3:] not in ([], ["yaw"]):
        raise InputFileError(
            f"a path CSV needs the header seconds,x,z[,yaw] or frame,x,z[,yaw]; got {','.join(header)!r}", path=path
        )
    if data.shape[1] != len(header) or not len(data):
        raise InputFileError(f"expected {len(header)} numbers a row under the header, got {data.shape}", path=path)
    return data[:, 0] * _TIME_COLUMNS[header[0]], data[:, 1:]


def _read_npy(path: Path) -> Any:
    if path.suffix.lower() not in SUFFIXES:
        raise InputFileError(f"unsupported file type {path.suffix!r}; expected one of {', '.join(SUFFIXES)}", path=path)
    if not path.is_file():
        raise InputFileError("file not found", path=path)
    try:
        return np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        raise InputFileError(f"cannot be read as a .npy path ({exc})", path=path) from None
