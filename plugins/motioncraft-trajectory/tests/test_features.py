"""Path files and arrays -> (x, z, sin yaw, cos yaw) at 30 Hz, and every bad input named."""

from __future__ import annotations

import numpy as np
import pytest

from motioncraft.errors import InputFileError
from motioncraft_trajectory.features import extract_features


def _csv(path, text: str):
    path.write_text(text, encoding="utf-8")
    return path


def test_a_seconds_csv_is_resampled_to_30_hz_and_heads_along_the_path(tmp_path):
    path = _csv(tmp_path / "p.csv", "seconds,x,z\n0,0,0\n1,0,1\n2,1,1\n")
    f = extract_features(path)
    assert f.shape == (61, 4) and f.dtype == np.float32
    np.testing.assert_allclose(f[15, :2], [0.0, 0.5], atol=1e-6)  # half-way along the first leg
    np.testing.assert_allclose(f[45, :2], [0.5, 1.0], atol=1e-6)
    # heading: +Z (yaw 0) on the first leg, +X (yaw pi/2) on the second
    np.testing.assert_allclose(f[10, 2:], [0.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(f[40, 2:], [1.0, 0.0], atol=1e-6)


def test_a_frame_csv_with_yaw_and_an_array_agree(tmp_path):
    path = _csv(tmp_path / "p.csv", "frame,x,z,yaw\n0,0,0,0\n30,1,0,1.5\n")
    f = extract_features(path)
    assert f.shape == (31, 4)
    np.testing.assert_allclose(np.arctan2(f[:, 2], f[:, 3]), np.linspace(0, 1.5, 31), atol=1e-5)
    samples = np.stack([np.linspace(0, 1, 31), np.zeros(31), np.linspace(0, 1.5, 31)], axis=-1)
    np.testing.assert_allclose(extract_features(samples, sample_rate=30), f, atol=1e-5)
    np.save(tmp_path / "p.npy", samples)
    np.testing.assert_allclose(extract_features(tmp_path / "p.npy"), f, atol=1e-5)


def test_a_standing_path_faces_forward():
    f = extract_features(np.zeros((10, 2)))
    np.testing.assert_allclose(f[:, 2:], np.tile([0.0, 1.0], (10, 1)))


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("time,x,z\n0,0,0\n", "needs the header seconds,x,z"),
        ("seconds,x,y\n0,0,0\n", "needs the header"),
        ("seconds,x,z\n0,0\n", "cannot be read|numbers a row"),
        ("seconds,x,z\n0,0,0\n0,1,1\n", "times must increase"),
        ("seconds,x,z\n0,nan,0\n", "NaN"),
        ("seconds,x,z\n-1,0,0\n", "negative time"),
    ],
)
def test_bad_csv_paths_name_the_file(tmp_path, text, match):
    path = _csv(tmp_path / "bad.csv", text)
    with pytest.raises(InputFileError, match=match) as err:
        extract_features(path)
    assert "bad.csv" in str(err.value)


def test_bad_arrays_and_files(tmp_path):
    with pytest.raises(InputFileError, match=r"\(N, 2\) x, z or \(N, 3\)"):
        extract_features(np.zeros((5, 4)))
    with pytest.raises(InputFileError, match="sample_rate"):
        extract_features(np.zeros((5, 2)), sample_rate=0)
    with pytest.raises(InputFileError, match="unsupported file type"):
        extract_features(tmp_path / "path.txt")
    with pytest.raises(InputFileError, match="not found"):
        extract_features(tmp_path / "missing.csv")
