"""The core's conformance suite on this plugin, and the example extractor's file inputs."""

from __future__ import annotations

import numpy as np
import pytest
from motioncraft.errors import InputFileError
from motioncraft.testing import ConformanceSuite

from motioncraft_trajectory.features import extract_features
from motioncraft_trajectory.spec import FEATURE_DIM, FEATURE_RATE, SPEC

#: 3 s of a random signal sampled at twice the feature rate
SAMPLE_RATE = 2 * FEATURE_RATE
SIGNAL = np.random.default_rng(0).standard_normal((int(3 * SAMPLE_RATE), FEATURE_DIM)).astype(np.float32)


class TestTrajectoryConformance(ConformanceSuite):
    spec = SPEC
    sample_input = SIGNAL
    sample_rate = SAMPLE_RATE


@pytest.mark.parametrize("suffix", [".npy", ".csv"])
def test_files_give_the_same_features_as_the_array(tmp_path, suffix):
    path = tmp_path / f"signal{suffix}"
    if suffix == ".npy":
        np.save(path, SIGNAL)
    else:
        header = ",".join(f"c{i}" for i in range(FEATURE_DIM))
        np.savetxt(path, SIGNAL, delimiter=",", header=header, comments="")
    expected = extract_features(SIGNAL, sample_rate=SAMPLE_RATE)
    np.testing.assert_allclose(extract_features(path, sample_rate=SAMPLE_RATE), expected, rtol=1e-5, atol=1e-5)


def test_bad_inputs_name_the_file(tmp_path):
    wrong = tmp_path / "wrong.npy"
    np.save(wrong, np.zeros((10, FEATURE_DIM + 1), np.float32))
    with pytest.raises(InputFileError, match="wrong.npy"):
        extract_features(wrong)
    with pytest.raises(InputFileError, match="unsupported file type"):
        extract_features(tmp_path / "signal.wav")
