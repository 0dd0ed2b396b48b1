from __future__ import annotations

import pytest
import torch

from motioncraft.errors import ConfigError
from motioncraft.evaluation.metrics import FaceL2
from motioncraft.motion.layout import FRAME_DIM, SLICES

EXPR = SLICES["face_expr"]


def batch(frames: int = 6):
    target = torch.zeros(2, frames, FRAME_DIM)
    generated = target.clone()
    generated[..., EXPR] = 0.5  # squared error 0.25 per coefficient
    generated[..., :66] = 3.0  # body values differ too: not part of Face L2
    present = torch.ones(2, FRAME_DIM, dtype=torch.bool)
    present[1, SLICES["face_expr"]] = False  # second sequence has no face data
    generated[1, :, EXPR] = 100.0
    return generated, target, present


def test_only_present_faces_on_valid_frames_count():
    generated, target, present = batch()
    frame_mask = torch.ones(2, 6, dtype=torch.bool)
    frame_mask[0, 4:] = False
    generated[0, 4:, EXPR] = 1e3  # padding
    metric = FaceL2()
    metric.update(generated, target, present, frame_mask)
    out = metric.compute()
    assert out["face_l2"].item() == pytest.approx(0.25)
    assert out["num_values"].item() == 4 * 50 and out["num_sequences"].item() == 1


def test_a_face_copied_from_the_ground_truth_is_refused():
    generated, target, present = batch()
    generated[0, :, EXPR] = target[0, :, EXPR]
    with pytest.raises(ConfigError, match="copied from the ground truth"):
        FaceL2().update(generated, target, present)
    metric = FaceL2(check_copied=False)
    metric.update(generated, target, present)
    assert metric.compute()["face_l2"].item() == 0.0


def test_no_face_data_at_all_is_undefined():
    generated, target, present = batch()
    present[:, EXPR] = False
    metric = FaceL2()
    metric.update(generated, target, present)
    with pytest.raises(ValueError, match="no sequence had face"):
        metric.compute()


def test_two_halves_merge():
    generated, target, present = batch()
    generated[0, :, EXPR] = torch.linspace(0, 1, 50)
    whole, a, b = FaceL2(), FaceL2(), FaceL2()
    whole.update(generated, target, present)
    a.update(generated[:1], target[:1], present[:1])
    b.update(generated[1:], target[1:], present[1:])
    a.merge_state(b)
    assert a.compute()["face_l2"].item() == pytest.approx(whole.compute()["face_l2"].item())
