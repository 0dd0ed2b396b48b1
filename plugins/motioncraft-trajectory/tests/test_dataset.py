"""Any dataset gets its trajectory track from its own motion, and the windows carry each window's path."""

from __future__ import annotations

import numpy as np
import pytest

from motioncraft.data.store import DatasetWriter, MotionStore
from motioncraft.errors import ConfigError
from motioncraft.motion.layout import FRAME_DIM, SLICES
from motioncraft_trajectory.dataset import TrajectoryWindows, build_path_dataset, main
from motioncraft_trajectory.path import motion_path
from motioncraft_trajectory.spec import NAME, WINDOW


def _source(path, frames=(150, 200)):
    rng = np.random.default_rng(0)
    with DatasetWriter(path, name="tiny", licence="CC0-1.0") as writer:
        for i, n in enumerate(frames):
            motion = (0.1 * rng.standard_normal((n, FRAME_DIM))).astype(np.float32)
            motion[:, SLICES["trans"].start + 2] = np.linspace(0, 3, n)  # walks 3 m along +Z
            writer.add(f"s{i}", motion, np.ones(FRAME_DIM, bool), "train", [f"a person walks, take {i}"])
    return path


def test_the_track_is_the_motions_own_path_and_windows_carry_it(tmp_path):
    source = _source(tmp_path / "src")
    with pytest.raises(ConfigError, match="no trajectory features"):
        TrajectoryWindows(MotionStore.open(source), "train")
    out = build_path_dataset(source, tmp_path / "out")
    store = MotionStore.open(out)
    assert store.modalities[NAME].rate == 30.0
    for seq in store:
        np.testing.assert_array_equal(store.features(seq, NAME), motion_path(store.motion(seq)))
    windows = TrajectoryWindows(store, "train", normalize=False)
    assert len(windows) == 2 + 3  # 120-frame windows every 30 frames: two of 150 frames, three of 200
    item = windows[4]
    assert item["motion"].shape == (WINDOW, FRAME_DIM) and item["start"] == 60
    seq = store.split("train")[1]
    np.testing.assert_array_equal(item["cond"][NAME].numpy(), motion_path(store.motion(seq))[60 : 60 + WINDOW])


def test_the_command_line_builds_it(tmp_path, capsys):
    source = _source(tmp_path / "src", frames=(130,))
    assert main([str(source), str(tmp_path / "out")]) == 0
    assert str(tmp_path / "out") in capsys.readouterr().out
    assert NAME in MotionStore.open(tmp_path / "out").modalities
