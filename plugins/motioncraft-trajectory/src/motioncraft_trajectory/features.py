"""Features of the trajectory condition.

``FEATURE_DIM`` channels per frame at ``FEATURE_RATE`` frames per second.

This example treats the condition as a generic per-frame signal and only resamples it: replace
:func:`extract_features` with your modality's real extractor, keeping its contract. The core calls
``extract_features(source, sample_rate=None)`` and expects a float32 array ``(T, FEATURE_DIM)`` at
``FEATURE_RATE`` Hz, where ``d`` seconds of input give ``T ~= d * FEATURE_RATE`` frames, and an
:class:`~motioncraft.errors.InputFileError` naming the file for any bad input.

Input: a ``.npy`` file or an array of shape ``(N,)`` (one channel; only when ``FEATURE_DIM`` is 1) or
``(N, FEATURE_DIM)``, or a ``.csv`` file of ``FEATURE_DIM`` numeric columns (one header line is skipped),
sampled at ``sample_rate`` Hz (default: ``FEATURE_RATE``, i.e. already at the feature rate). Other rates are
resampled with a polyphase anti-aliasing filter (:func:`scipy.signal.resample_poly`), so ``N`` samples
give ``ceil(N * FEATURE_RATE / sample_rate)`` frames.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
from motioncraft.errors import InputFileError
from scipy.signal import resample_poly

from motioncraft_trajectory.spec import FEATURE_DIM, FEATURE_RATE, NAME

#: file types :func:`extract_features` reads
SUFFIXES = (".npy", ".csv")


def extract_features(source: str | Path | np.ndarray, sample_rate: float | None = None) -> np.ndarray:
    """Features ``(T, FEATURE_DIM)`` float32 at ``FEATURE_RATE`` Hz from a file or an array (see the module doc)."""
    path = Path(source) if isinstance(source, str | Path) else None
    signal = _read(path) if path is not None else np.asarray(source)
    rate = FEATURE_RATE if sample_rate is None else sample_rate
    signal = _check(signal, rate, path)
    if rate != FEATURE_RATE:
        ratio = Fraction(FEATURE_RATE / rate).limit_denominator(1000)
        signal = resample_poly(signal, ratio.numerator, ratio.denominator, axis=0, padtype="line")
    return np.ascontiguousarray(signal, dtype=np.float32)


def _read(path: Path) -> np.ndarray:
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise InputFileError(f"unsupported file type {suffix!r}; expected one of {', '.join(SUFFIXES)}", path=path)
    if not path.is_file():
        raise InputFileError("file not found", path=path)
    try:
        if suffix == ".npy":
            return np.load(path, allow_pickle=False)
        with path.open(encoding="utf-8") as f:
            first = f.readline()
        return np.loadtxt(path, delimiter=",", ndmin=2, skiprows=0 if _numeric(first) else 1)
    except (OSError, ValueError, EOFError, UnicodeDecodeError) as exc:
        raise InputFileError(f"cannot be read as a numeric {suffix[1:]} signal ({exc})", path=path) from None


def _numeric(line: str) -> bool:
    try:
        [float(v) for v in line.split(",")]
    except ValueError:
        return False
    return True


def _check(signal: Any, rate: Any, path: Path | None) -> np.ndarray:
    def bad(message: str) -> InputFileError:
        return InputFileError(message, path=path)

    if isinstance(rate, bool) or not isinstance(rate, int | float) or not rate > 0:
        raise bad(f"sample_rate must be a positive number of samples per second, got {rate!r}")
    if signal.dtype.kind not in "fiu":
        raise bad(f"the {NAME} signal must be numeric, got dtype {signal.dtype}")
    if signal.ndim == 1 and FEATURE_DIM == 1:
        signal = signal[:, None]
    if signal.ndim != 2 or signal.shape[1] != FEATURE_DIM or signal.shape[0] < 1:
        raise bad(f"the {NAME} signal has shape {signal.shape}; expected (N, {FEATURE_DIM}) with N >= 1")
    signal = signal.astype(np.float64)
    if not np.isfinite(signal).all():
        raise bad(f"the {NAME} signal contains NaN or infinite values")
    return signal
