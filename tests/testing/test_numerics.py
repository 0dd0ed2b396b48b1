"""ULP-scaled comparisons: pass at rounding level, fail beyond it, scale per column, accept tensors."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from motioncraft.testing.numerics import FLOAT32_EPS, assert_close_ulps, ulp_tolerance


def test_tolerance_is_ulps_of_the_scale() -> None:
    assert FLOAT32_EPS == 2.0**-23
    np.testing.assert_allclose(ulp_tolerance([1.0, 467.0], ulps=4), [4 * 2.0**-23, 4 * 467 * 2.0**-23])
    assert ulp_tolerance(1.0, ulps=1, dtype=np.float64) == 2.0**-52
    with pytest.raises(ValueError, match="ulps"):
        ulp_tolerance(1.0, ulps=-1)


def test_rounding_level_differences_pass_and_larger_ones_fail() -> None:
    x = np.linspace(-467, 467, 101, dtype=np.float32)
    one_ulp = np.nextafter(x, np.float32(np.inf))
    assert_close_ulps(one_ulp, x, ulps=1)
    with pytest.raises(AssertionError, match=r"1 of 101 values differ by more than 4 float32 ULPs"):
        bumped = x.copy()
        bumped[7] += 467 * 8 * FLOAT32_EPS
        assert_close_ulps(bumped, x, ulps=4)


def test_scale_per_column() -> None:
    expected = np.array([[500.0, 0.5], [-300.0, 0.25]], np.float32)
    actual = expected + np.array([[1e-4, 0.0], [0.0, 1e-4]], np.float32)
    # 1e-4 is ~2 ULPs at 500 but ~1700 ULPs at 0.5: scaled by the whole array, both pass ...
    assert_close_ulps(actual, expected, ulps=4)
    # ... scaled per column, the small column's error is caught
    with pytest.raises(AssertionError, match=r"worst at \(1, 1\)"):
        assert_close_ulps(actual, expected, ulps=4, scale=np.abs(expected).max(axis=0))


def test_tensors_dtypes_shapes_and_nonfinite() -> None:
    t = torch.randn(4, 3)
    assert_close_ulps(t, t.clone())
    d = t.double()
    with pytest.raises(AssertionError, match="float64 ULPs"):  # float64 values: float64 ULPs by default ...
        assert_close_ulps(d + 1e-9, d, ulps=1)
    assert_close_ulps(d + 1e-9, d, ulps=1, dtype=np.float32)  # ... or the precision they were computed in
    assert_close_ulps(d.float(), d, ulps=1)  # the coarser of the two dtypes
    with pytest.raises(AssertionError, match="shapes differ"):
        assert_close_ulps(t, t[:2])
    with pytest.raises(AssertionError, match="NaN/inf"):
        assert_close_ulps(np.array([np.nan, 1.0]), np.array([1.0, 1.0]))
    assert_close_ulps(np.array([np.nan, np.inf, 1.0]), np.array([np.nan, np.inf, 1.0]))
