"""Building the synthetic dataset: determinism, splits, neutral absent values, and a small build on disk."""

from __future__ import annotations

import importlib.util
from collections import Counter

import numpy as np
import pytest

from motioncraft.data.synth.actions import ACTION_NAMES, ACTIONS
from motioncraft.data.synth.build import (
    DEFAULT_TEXT,
    SPLIT_CYCLE,
    TEXT_ACTION_CYCLE,
    generate,
    text_split,
)
from motioncraft.data.synth.tracks import present_mask
from motioncraft.errors import ConfigError
from motioncraft.motion.layout import SLICES
from motioncraft.testing.numerics import assert_close_ulps


@pytest.mark.parametrize("kind", ["text", "speech", "music"])
def test_same_seed_same_arrays_other_seed_different(kind, bodies, one_thread):
    indices = range(3) if kind == "text" else range(1)
    a = generate(kind, indices, seed=1, bodies=bodies)
    b = generate(kind, indices, seed=1, bodies=bodies)
    c = generate(kind, indices, seed=2, bodies=bodies)
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x.motion, y.motion) and x.captions == y.captions and x.meta == y.meta
        if x.audio is not None:
            assert np.array_equal(x.audio[0], y.audio[0])
    assert any(
        x.motion.shape != z.motion.shape or not np.array_equal(x.motion, z.motion) for x, z in zip(a, c, strict=True)
    )


def test_a_sequence_does_not_depend_on_its_batch(bodies, one_thread):
    alone = generate("text", [5], seed=0, bodies=bodies)[0]
    batched = generate("text", range(3, 8), seed=0, bodies=bodies)[2]
    assert alone.id == batched.id and alone.motion.shape == batched.motion.shape
    # The batch is posed in one float64 pass over all its frames: vectorised kernels treat a row differently by
    # where it falls in the buffer (SIMD body or scalar tail), so float64 results may differ in their last bits,
    # which the float32 storage hides except at a rounding tie: at most 1 float32 ULP of a column's magnitude.
    assert_close_ulps(alone.motion, batched.motion, ulps=1, scale=np.abs(batched.motion).max(axis=0))


def test_default_splits_cover_every_action_and_leave_enough_test_clips():
    splits = [text_split(i) for i in range(DEFAULT_TEXT)]
    counts = Counter(splits)
    assert counts["test"] >= 64 and counts["val"] >= 64  # R-Precision in batches of 32 needs >= 64
    assert 0.75 < counts["train"] / DEFAULT_TEXT < 0.85
    for split in ("train", "val", "test"):
        covered = {TEXT_ACTION_CYCLE[i % len(TEXT_ACTION_CYCLE)] for i, s in enumerate(splits) if s == split}
        assert covered == set(ACTION_NAMES), split
    assert Counter(SPLIT_CYCLE) == {"train": 8, "val": 1, "test": 1}


def test_walking_forward_is_the_commonest_first_action():
    # Walking is the commonest action of real captions; with every action once, 15 training clips walked forward.
    rng = np.random.default_rng(0)
    forward = np.mean([ACTIONS["walk"].sample(rng).direction == "forward" for _ in range(4000)])
    assert abs(forward - 0.5) < 0.03  # weights 3:1:1:1 over forward, backward and the two circles
    walk_forward = TEXT_ACTION_CYCLE.count("walk") * forward
    assert walk_forward > 1.5 * max(TEXT_ACTION_CYCLE.count(a) for a in ACTION_NAMES if a != "walk")
    assert set(TEXT_ACTION_CYCLE) == set(ACTION_NAMES)


def test_values_are_finite_and_neutral_where_absent(bodies, one_thread):
    mask = present_mask()
    assert not mask[SLICES["face_shape"]].any() and mask.sum() == 322 - 100
    for kind in ("text", "speech", "music"):
        for seq in generate(kind, range(2 if kind == "text" else 1), seed=0, bodies=bodies):
            assert seq.motion.dtype == np.float32 and np.isfinite(seq.motion).all()
            assert not seq.motion[:, ~mask].any()
            assert seq.motion[:, SLICES["pose_hand"]].std(axis=0).max() > 0.01  # fingers move
            assert seq.motion[:, SLICES["face_expr"]][:, :5].std(axis=0).min() > 0.01  # expressions move
            assert not seq.motion[:, SLICES["face_expr"]][:, 5:].any()
            assert seq.split in ("train", "val", "test") and seq.captions


def _store_and_plugins_ready() -> str | None:
    if importlib.util.find_spec("motioncraft.data.store") is None:
        return "motioncraft.data.store is not available"
    try:
        from motioncraft.plugins.registry import get_modality

        for name in ("speech", "music"):
            get_modality(name).load_extractor()
    except Exception as exc:  # any plugin problem means: cannot run this end-to-end test here
        return f"speech/music plugins are not usable ({exc})"
    return None


def test_build_rejects_bad_sizes(tmp_path):
    with pytest.raises(ConfigError):
        from motioncraft.data.synth import build_synth

        build_synth(tmp_path / "x", num_text=-1, num_speech=0, num_music=0, progress=False)
    with pytest.raises(ConfigError):
        build_synth(tmp_path / "y", num_text=0, num_speech=0, num_music=0, progress=False)


def test_small_build_through_the_store(tmp_path):
    reason = _store_and_plugins_ready()
    if reason:
        pytest.skip(reason)
    from motioncraft.data.store import MotionStore
    from motioncraft.data.synth import build_synth

    num_text = 2 * len(TEXT_ACTION_CYCLE) + 1  # > 2 cycles of actions: test and val come early
    out = build_synth(tmp_path / "synth", num_text=num_text, num_speech=2, num_music=2, seed=4, progress=False)
    store = MotionStore.open(out)
    assert len(store) == num_text + 4
    assert store.manifest["params"]["seed"] == 4
    assert "NOT a substitute for MC-Bench" in store.manifest["description"]
    kinds = Counter(s.meta["kind"] for s in store)
    assert kinds == {"text": num_text, "speech": 2, "music": 2}
    assert {s.split for s in store} == {"train", "val", "test"}
    for s in store:
        motion = store.motion(s)
        assert motion.shape == (s.num_frames, 322) and np.isfinite(motion).all()
        assert np.array_equal(store.present(s), present_mask())
        if s.meta["kind"] == "text":
            assert len(s.captions) == 3 and not s.features and s.audio is None
        else:
            modality = s.meta["kind"]
            feats = store.features(s, modality)
            assert feats.shape[1] == {"speech": 2, "music": 35}[modality]
            assert abs(feats.shape[0] - s.num_frames) <= 2
            assert store.audio_path(s).is_file()
    # the arrays on disk are the generated ones
    again = generate("text", [7], seed=4)[0]
    assert np.array_equal(store.motion(store.index_of(again.id)), again.motion)
