"""Floating-point comparisons that hold on any CPU: tolerances in units of the dtype's rounding.

Two computations of the same quantity in a different order (a signal in chunks or whole, a batch row or
the row alone, one BLAS kernel or another) agree only up to rounding, and how far depends on the CPU:
the SIMD width, the BLAS kernel and its blocking change the order of the sums. A test that wants them
equal must therefore allow a few units in the last place (ULPs) **of the magnitude the result was
computed from** -- not of the result itself, which may be a small difference of large numbers::

    from motioncraft.testing.numerics import assert_close_ulps

    # MFCCs: a DCT of a log-mel spectrogram; rounding scales with the largest coefficient of each row
    assert_close_ulps(chunked, whole, ulps=16, scale=np.abs(whole).max(axis=0))

The tolerance is ``ulps * eps(dtype) * scale`` (``eps`` is one ULP at 1.0, so this is at least ``ulps``
ULPs at ``scale``). ``scale`` defaults to the largest ``|expected|``; pass an array to scale per column
or per element. A real bug (a frame off by one, a wrong boundary) moves values by far more than a few
ULPs of their magnitude, so such a test still fails on it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["FLOAT32_EPS", "assert_close_ulps", "ulp_tolerance"]

#: one float32 ULP at 1.0 (2**-23)
FLOAT32_EPS = float(np.finfo(np.float32).eps)


def _numpy(x: Any) -> np.ndarray:
    if hasattr(x, "detach"):  # a torch tensor, without importing torch
        x = x.detach().cpu()
        if str(x.dtype) == "torch.bfloat16":
            x = x.float()
        x = x.numpy()
    return np.asarray(x)


def ulp_tolerance(scale: Any, *, ulps: float, dtype: Any = np.float32) -> np.ndarray:
    """``ulps`` units in the last place of ``dtype`` at magnitude ``scale`` (an absolute tolerance)."""
    if ulps < 0:
        raise ValueError(f"ulps must be >= 0, got {ulps}")
    return ulps * float(np.finfo(dtype).eps) * np.abs(_numpy(scale)).astype(np.float64)


def assert_close_ulps(
    actual: Any,
    expected: Any,
    *,
    ulps: float = 4,
    scale: Any = None,
    dtype: Any = None,
    msg: str = "",
) -> None:
    """Assert ``|actual - expected| <= ulps * eps(dtype) * scale`` elementwise (same shape, both finite).

    ``actual``/``expected``: numpy arrays, torch tensors or numbers. ``dtype`` defaults to the coarser of
    the two dtypes (the precision the values were computed in; float32 for integers); ``scale`` to the
    largest ``|expected|``, or pass the magnitude of the values the result was computed from (broadcast
    against ``expected``).
    """
    a, e = _numpy(actual), _numpy(expected)
    where = f"{msg}: " if msg else ""
    if a.shape != e.shape:
        raise AssertionError(f"{where}shapes differ: {a.shape} vs {e.shape}")
    if dtype is None:
        floats = [x.dtype for x in (a, e) if np.issubdtype(x.dtype, np.floating)]
        dtype = max(floats, key=lambda d: np.finfo(d).eps) if floats else np.float32
    a64, e64 = a.astype(np.float64), e.astype(np.float64)
    finite = np.isfinite(a64) & np.isfinite(e64)
    if not np.array_equal(a64[~finite], e64[~finite], equal_nan=True):
        raise AssertionError(f"{where}NaN/inf values differ in place or sign")
    if scale is None:
        scale = np.abs(e64[finite]).max(initial=0.0)
    scale = np.broadcast_to(np.abs(_numpy(scale)).astype(np.float64), e.shape)
    tol = ulp_tolerance(scale, ulps=ulps, dtype=dtype)
    err = np.zeros(e.shape)
    err[finite] = np.abs(a64[finite] - e64[finite])
    bad = err > tol
    if bad.any():
        worst = np.unravel_index(np.argmax(np.where(bad, err - tol, -np.inf)), e.shape)
        eps = float(np.finfo(dtype).eps)
        raise AssertionError(
            f"{where}{int(bad.sum())} of {e.size} values differ by more than {ulps:g} {np.dtype(dtype).name} ULPs "
            f"of their scale; worst at {tuple(int(i) for i in worst)}: {a64[worst]!r} vs {e64[worst]!r}, "
            f"|diff| {err[worst]:.3g} = {err[worst] / (eps * scale[worst]) if scale[worst] else np.inf:.3g} ULPs "
            f"of scale {scale[worst]:.3g} (tolerance {tol[worst]:.3g})"
        )
