"""Statistics of the values a model with a canonical frame / root velocity sees."""

from __future__ import annotations

import numpy as np

from motioncraft.data.model_stats import STEP_STD_FLOOR, representation_stats, with_height_std
from motioncraft.data.store import DatasetWriter, MotionStore
from motioncraft.motion.representation import CHANGED_DIMS, MotionRepresentation


def _walkers(out, n: int = 6):
    rng = np.random.default_rng(0)
    with DatasetWriter(out, name="walkers", licence="CC0-1.0", sources=[]) as w:
        for i in range(n):
            f = 90
            m = rng.normal(scale=0.1, size=(f, 322)).astype(np.float32)
            yaw = rng.uniform(-3, 3)
            m[:, 0:3] = [0.0, yaw, 0.0]
            speed = 0.01 * (i + 1)  # 1..6 cm a frame along the body's forward axis
            m[:, 309] = 3.0 + speed * np.sin(yaw) * np.arange(f)
            m[:, 310] = 0.9
            m[:, 311] = -2.0 + speed * np.cos(yaw) * np.arange(f)
            w.add(f"w{i}", motion=m, present=np.ones(322, dtype=bool), split="train", captions=["a person walks"])
    return MotionStore.open(out)


def test_changed_values_are_measured_and_the_rest_kept(tmp_path):
    store = _walkers(tmp_path / "d")
    rep = MotionRepresentation(canonical=True, root="velocity")
    stats = representation_stats([store], rep, store.stats, window=60)
    others = np.setdiff1d(np.arange(322), CHANGED_DIMS)
    np.testing.assert_array_equal(stats.mean[others], store.stats.mean[others])
    np.testing.assert_array_equal(stats.std[others], store.stats.std[others])
    # canonical windows face +Z: the forward step (z) averages the speeds over frames 1..59 of each window
    # (frame 0 has step 0), the sideways step (x) is ~0 and floored at 1 mm
    speeds = 0.01 * np.arange(1, 7)
    assert (
        stats.mean[311] == np.float32(np.mean(speeds) * 59 / 60)
        or abs(stats.mean[311] - np.mean(speeds) * 59 / 60) < 1e-6
    )
    assert abs(stats.mean[309]) < 1e-6 and stats.std[309] == np.float32(STEP_STD_FLOOR)
    assert stats.mean[310] == np.float32(0.9) or abs(stats.mean[310] - 0.9) < 1e-6
    # raw positions spread metres; the steps only centimetres
    assert store.stats.std[311] > 0.5 and stats.std[311] < 0.03


def test_identity_representation_returns_the_dataset_statistics(tmp_path):
    store = _walkers(tmp_path / "d", n=2)
    assert representation_stats([store], MotionRepresentation(), store.stats) is store.stats


def test_zero_mean_steps_centre_the_steps_on_standing_still(tmp_path):
    store = _walkers(tmp_path / "d")
    rep = MotionRepresentation(canonical=True, root="velocity")
    plain = representation_stats([store], rep, store.stats, window=60)
    zero = representation_stats([store], rep, store.stats, window=60, zero_mean_steps=True)
    # the forward step's mean moves to 0 and its scale becomes the root mean square sqrt(var + mean^2)
    assert zero.mean[311] == 0.0 and plain.mean[311] > 0.02
    rms = np.sqrt(plain.var[311] + plain.mean[311] ** 2)
    assert abs(zero.std[311] - rms) < 1e-6 and zero.std[311] > plain.std[311]
    # the sideways step stays at its floor; height, orientation and every other value are untouched
    assert zero.mean[309] == 0.0 and zero.std[309] == np.float32(STEP_STD_FLOOR)
    keep = np.setdiff1d(np.arange(322), [309, 311])
    np.testing.assert_array_equal(zero.mean[keep], plain.mean[keep])
    np.testing.assert_array_equal(zero.std[keep], plain.std[keep])


def test_zero_mean_steps_leave_an_absolute_root_alone(tmp_path):
    store = _walkers(tmp_path / "d", n=2)
    rep = MotionRepresentation(canonical=True, root="absolute")
    plain = representation_stats([store], rep, store.stats, window=60)
    zero = representation_stats([store], rep, store.stats, window=60, zero_mean_steps=True)
    np.testing.assert_array_equal(zero.mean, plain.mean)
    np.testing.assert_array_equal(zero.std, plain.std)


def test_with_height_std_replaces_the_height_spread_only(tmp_path):
    store = _walkers(tmp_path / "d")
    plain = representation_stats([store], MotionRepresentation(canonical=True, root="velocity"), store.stats, window=60)
    scaled = with_height_std(plain, 0.02)
    assert scaled.std[310] == np.float32(0.02) and plain.std[310] != np.float32(0.02)
    keep = np.setdiff1d(np.arange(322), [310])
    np.testing.assert_array_equal(scaled.std[keep], plain.std[keep])
    np.testing.assert_array_equal(scaled.mean, plain.mean)
    np.testing.assert_array_equal(scaled.var, plain.var)
