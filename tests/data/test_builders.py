"""The builders table and the mix builder."""

from __future__ import annotations

import numpy as np
import pytest

from motioncraft.data import builders
from motioncraft.data.builders import BUILDERS, build_mix, load_builder
from motioncraft.data.stats import StatsAccumulator
from motioncraft.data.store import MotionStore
from motioncraft.errors import ConfigError


def test_table_names_the_paper_datasets():
    assert {"synth", "humanml3d", "beat2", "finedance", "mix"} <= set(BUILDERS)
    assert load_builder("mix") is build_mix


def test_unknown_and_unavailable_builders(monkeypatch):
    with pytest.raises(ConfigError, match="unknown dataset 'amass'.*humanml3d"):
        load_builder("amass")
    monkeypatch.setattr(builders, "BUILDERS", {"ghost": "motioncraft.data.converters.ghost_dataset:build"})
    with pytest.raises(ConfigError, match="not available"):
        load_builder("ghost")
    monkeypatch.setattr(builders, "BUILDERS", {"needs": "motioncraft.data.builders:no_such_function"})
    with pytest.raises(ConfigError, match="broken"):
        load_builder("needs")


def test_mix_of_two_datasets(tmp_path, seq_factory, write_dataset_dir):
    a = write_dataset_dir(tmp_path / "a", seq_factory(4, seed=1, audio=True), name="alpha")
    seqs_b = seq_factory(3, seed=2)
    for s in seqs_b:
        s["present"][66:156] = False  # no hands in beta
        del s["features"]
    b = write_dataset_dir(tmp_path / "b", seqs_b, name="beta")
    out = build_mix([a, b], tmp_path / "mix", progress=False)
    mix, sa, sb = MotionStore.open(out), MotionStore.open(a), MotionStore.open(b)
    assert len(mix) == 7
    assert {s.id for s in mix} == {f"alpha/{s.id}" for s in sa} | {f"beta/{s.id}" for s in sb}
    for src in (sa, sb):
        for s in src:
            m = mix.index_of(f"{src.name}/{s.id}")
            assert mix[m].split == s.split and mix[m].captions == s.captions
            np.testing.assert_array_equal(mix.motion(m), src.motion(s.index))
            np.testing.assert_array_equal(mix.present(m), src.present(s.index))
            assert ("speech" in mix[m].features) == ("speech" in s.features)
            assert (mix.audio_path(m) is None) == (src.audio_path(s.index) is None)
    # statistics over the union's train split, present values only
    acc = StatsAccumulator(322)
    for src in (sa, sb):
        for s in src.split("train"):
            acc.update(src.motion(s.index), src.present(s.index))
    expected = acc.result()
    np.testing.assert_allclose(mix.stats.mean, expected.mean, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(mix.stats.std, expected.std, rtol=1e-5)
    assert mix.stats.count[70] < mix.stats.count[10]  # hands are missing from beta's frames
    assert "alpha: CC0-1.0" in mix.manifest["licences"]


def test_mix_refuses_clashes(tmp_path, seq_factory, write_dataset_dir):
    a = write_dataset_dir(tmp_path / "a", seq_factory(2, seed=1), name="same")
    b = write_dataset_dir(tmp_path / "b", seq_factory(2, seed=2), name="same")
    with pytest.raises(ConfigError, match="distinct dataset names"):
        build_mix([a, b], tmp_path / "mix", progress=False)
    c = write_dataset_dir(tmp_path / "c", seq_factory(2, seed=3, speech_rate=60.0), name="fast", rate=60.0)
    with pytest.raises(ConfigError, match="rate 60"):
        build_mix([a, c], tmp_path / "mix", progress=False)
    assert not (tmp_path / "mix").exists()
