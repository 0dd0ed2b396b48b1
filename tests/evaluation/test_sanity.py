"""Motion-sanity scoring inside ``evaluate``: generators with the failures of issue 12 are flagged against the GT.

The dataset holds clips with known trajectories (walking forward 1.2 m/s, walking backward, waving in place)
and synthetic-style action metadata; the generators are stand-ins with known defects, so no model is needed.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from motioncraft.data.store import DatasetWriter, MotionStore
from motioncraft.evaluation.report import render_markdown, write_results
from motioncraft.evaluation.runner import EvalSettings, evaluate
from motioncraft.evaluation.sanity import TRAVELLING, SanityInfo, sanity_metrics, travel_group
from motioncraft.motion.layout import FPS, FRAME_DIM, SLICES, joint_dims

TRANS = SLICES["trans"]
ACTIONS = (("walk", "forward", 1.2), ("walk", "backward", -0.6), ("wave", None, 0.0))


def clip(frames: int, speed: float, phase: float) -> np.ndarray:
    """The rest pose travelling along z at ``speed`` m/s with a swinging right shoulder (smooth, on the floor)."""
    t = np.arange(frames) / FPS
    motion = np.zeros((frames, FRAME_DIM), dtype=np.float32)
    motion[:, TRANS.start + 2] = speed * t
    motion[:, joint_dims(17).start + 2] = 0.6 * np.sin(2 * np.pi * 0.8 * t + phase)
    return motion


@pytest.fixture(scope="module")
def walking_data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sanity") / "data"
    present = np.ones(FRAME_DIM, dtype=bool)
    present[SLICES["face_expr"].start : SLICES["face_shape"].stop] = False
    with DatasetWriter(out, name="walks", licence="CC0-1.0") as writer:
        for i in range(12):
            action, direction, speed = ACTIONS[i % 3]
            frames = 60 + 6 * i
            meta = {"kind": "text", "actions": [{"action": action, "direction": direction, "side": None}]}
            writer.add(f"c{i:02d}", motion=clip(frames, speed, i), present=present, split="test",
                       captions=[f"a person does {action} number {i}"], meta=meta)  # fmt: skip
    return out


class Defective:
    """The ground truth with issue 12's defects: the root kept in place (``stay``) and/or shaking ``±shake`` m a
    frame, the body turning ``speed`` times as fast (time-compressed and looped)."""

    def __init__(self, *, stay: bool = False, shake: float = 0.0, speed: int = 1):
        self.stay, self.shake, self.speed = stay, shake, speed

    def __call__(self, batch, seed):
        out = []
        for i, n in enumerate(batch["num_frames"].tolist()):
            motion = batch["motion"][i, :n].clone()
            if self.speed != 1:
                idx = (torch.arange(n) * self.speed) % n
                motion[:, SLICES["pose_body"]] = motion[idx, SLICES["pose_body"]]
            if self.stay:
                motion[:, TRANS] = motion[:1, TRANS]
            if self.shake:
                motion[:, TRANS.start] += self.shake * (1 - 2 * (torch.arange(n) % 2))
            out.append(motion)
        return out


def run(data: Path, generator, **settings):
    return evaluate(generator, data, EvalSettings(task="t2m", repeats=2, sanity_only=True, **settings))


def metric(results, key, row=1):
    return results["rows"][row]["metrics"][key]["mean"]


def test_a_perfect_generator_matches_the_ground_truth_row(walking_data):
    results = run(walking_data, Defective())
    assert results["metrics"] == [] and results["evaluator"] is None
    assert results["sanity"]["metrics"] == list(sanity_metrics(None))
    gt, model = results["rows"]
    for key in ("root_travel", "root_step", "root_jitter", "body_angular_speed", "joint_jerk", "foot_skating"):
        assert model["metrics"][key]["mean"] == pytest.approx(gt["metrics"][key]["mean"], rel=1e-9)
    assert metric(results, "travel_ratio") == pytest.approx(1.0, rel=1e-9)
    assert metric(results, "energy_body") == pytest.approx(1.0, rel=1e-9) == metric(results, "energy_body", 0)
    assert gt["counts"]["root_step"] == {"num_sequences": 12, "num_frames": sum(59 + 6 * i for i in range(12))}
    # the floor is the real data's: the rest pose's toes, standing on it, never below it
    assert metric(results, "penetration_frames", 0) == 0.0


def test_a_generator_that_stays_in_place_is_flagged_by_travel(walking_data):
    results = run(walking_data, Defective(stay=True))
    assert metric(results, "travel_ratio") == 0.0 and metric(results, "travel_ratio", 0) == 1.0
    assert metric(results, "root_travel") == 0.0 < metric(results, "root_travel", 0)
    groups = {g["group"]: g for g in results["sanity"]["travel"]["groups"]}
    assert set(groups) == {"walk forward", "walk backward", "wave"}
    walk = groups["walk forward"]
    assert walk["num_clips"] == 4 and walk["travelling"] and walk["generated_median"]["mean"] == 0.0
    lengths = [(60 + 6 * i - 1) / FPS for i in (0, 3, 6, 9)]
    assert walk["gt_median"] == pytest.approx(1.2 * np.median(lengths), rel=1e-6)  # float32 storage
    assert groups["wave"]["gt_median"] == 0.0 and not groups["wave"]["travelling"] and groups["wave"]["ratio"] is None
    assert results["sanity"]["travel"]["grouping"] == "first action and direction (sequence metadata)"
    assert TRAVELLING == 0.5


def test_a_shaking_root_is_flagged_by_step_and_jitter(walking_data):
    results = run(walking_data, Defective(shake=0.01))
    assert metric(results, "root_jitter", 0) == pytest.approx(0.0, abs=1e-3)  # float32 storage of metres
    assert metric(results, "root_jitter") == pytest.approx(4.0, rel=0.05)  # +-1 cm: 4 cm second difference
    assert metric(results, "root_step") > 1.5 * metric(results, "root_step", 0)  # 2 cm sideways on 0-4 forward
    assert metric(results, "joint_jerk") > 100 * metric(results, "joint_jerk", 0)
    assert metric(results, "travel_ratio") == pytest.approx(1.0, abs=0.05)  # it still gets there


def test_gesturing_too_fast_is_flagged_by_angular_speed_and_energy(walking_data):
    results = run(walking_data, Defective(speed=3))
    assert metric(results, "body_angular_speed") > 2.5 * metric(results, "body_angular_speed", 0)
    # the right arm swings 3x as fast on top of the same root: the fingers, then the body, move faster
    assert metric(results, "energy_hands") > 1.4 and metric(results, "energy_body") > 1.05
    assert metric(results, "energy_hands", 0) == 1.0


def test_results_md_shows_the_sanity_and_travel_tables(walking_data, tmp_path):
    results = run(walking_data, Defective(stay=True))
    _, md_path = write_results(results, tmp_path)
    text = md_path.read_text()
    assert "## Motion sanity" in text and "| Method | Root travel (m) | Travel ratio (gen/GT) |" in text
    assert "### Root travel per group of test clips" in text and "| walk forward | 4 |" in text
    assert "R Precision" not in text  # sanity only: no paper table
    assert json.loads((tmp_path / "results.json").read_text())["sanity"]["floor_y"] == results["sanity"]["floor_y"]
    assert render_markdown(json.loads((tmp_path / "results.json").read_text())) == text  # re-rendered from JSON


def test_groups_by_caption_without_action_metadata(walking_data):
    store = MotionStore.open(walking_data)
    info = store.split("test")[0]
    assert travel_group(info) == "walk forward"
    bare = type(info)(**{**info.__dict__, "meta": {}, "captions": ("A person Walks.", "other")})
    assert travel_group(bare) == "a person walks"
    assert SanityInfo("Root step", "cm/frame").header == "Root step (cm/frame)"


def test_speech_windows_get_sanity_rows_without_travel_groups(tmp_path):
    out = tmp_path / "speech"
    present = np.ones(FRAME_DIM, dtype=bool)
    with DatasetWriter(out, name="talks", licence="CC0-1.0", modalities={"speech": 30.0}) as writer:
        for i in range(3):
            n = 130
            features = {"speech": np.zeros((n, 2), dtype=np.float32)}
            writer.add(f"t{i}", motion=clip(n, 0.0, i), present=present, split="test", captions=["a speech"],
                       features=features)  # fmt: skip
    generator = Defective(speed=3)
    generator.modalities = ("speech",)
    results = evaluate(generator, out, EvalSettings(task="s2g", repeats=1, sanity_only=True))
    assert "travel_ratio" not in results["sanity"]["metrics"] and "travel" not in results["sanity"]
    assert results["rows"][1]["counts"]["root_step"]["num_sequences"] == 6  # 2 windows of 64 per talk
    assert metric(results, "energy_body") > 1.5


def test_scoring_loose_motions_against_an_evaluations_floor_and_speeds(walking_data):
    from motioncraft.evaluation.sanity import score_motions

    results = run(walking_data, Defective())
    speeds = results["sanity"]["gt_speed"]
    assert speeds["body"] > 0 and speeds["hands"] > 0
    walk = torch.from_numpy(clip(91, 1.2, 0.0)).double()
    scores = score_motions([walk, walk[:31]], floor=results["sanity"]["floor_y"])
    values, counts, notes = scores.compute(("root_travel", "root_step", "penetration_frames"))
    assert values["root_travel"] == pytest.approx((3.6 + 1.2) / 2, rel=1e-6) and notes == []
    assert values["root_step"] == pytest.approx(4.0, rel=1e-6) and values["penetration_frames"] == 0.0
    assert counts["root_step"] == {"num_sequences": 2, "num_frames": 90 + 30}
    assert float(scores.energy.compute()["speed_body_generated"]) > 1.2  # the root's 1.2 m/s and the arm
