"""The core's conformance suite on the trajectory plugin, from an array of path samples."""

from __future__ import annotations

import numpy as np

from motioncraft.testing import ConformanceSuite
from motioncraft_trajectory.spec import FEATURE_RATE, SPEC

#: 3 s of a curving walk (x, z, yaw) sampled at twice the feature rate
SAMPLE_RATE = 2 * FEATURE_RATE
_T = np.arange(int(3 * SAMPLE_RATE)) / SAMPLE_RATE
PATH = np.stack([np.sin(_T), 1.2 * _T, 0.3 * _T], axis=-1).astype(np.float32)


class TestTrajectoryConformance(ConformanceSuite):
    spec = SPEC
    sample_input = PATH
    sample_rate = SAMPLE_RATE
