"""Test helpers for code built on MotionCraft: the modality-plugin conformance suite.

A plugin's tests call :func:`run_conformance` or subclass :class:`ConformanceSuite`::

    from motioncraft.testing import ConformanceSuite
    from motioncraft_mysignal.spec import SPEC

    class TestMySignalConformance(ConformanceSuite):
        spec = SPEC
        sample_input = np.zeros((120, 4), np.float32)  # 2 s of a 4-channel signal
        sample_rate = 60

Importing this package does not import torch; the checks import it when they run.
"""

from __future__ import annotations

from motioncraft.testing.conformance import (
    ConformanceSuite,
    check_encoder,
    check_features,
    check_scoring,
    check_spec,
    check_training,
    check_zero_init,
    resolve_spec,
    run_conformance,
)

__all__ = [
    "ConformanceSuite",
    "check_encoder",
    "check_features",
    "check_scoring",
    "check_spec",
    "check_training",
    "check_zero_init",
    "resolve_spec",
    "run_conformance",
]
