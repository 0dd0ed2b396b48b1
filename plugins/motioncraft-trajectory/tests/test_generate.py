"""A path file reaches the branch through ``generate(conditions=...)`` and changes the motion."""

from __future__ import annotations

import json

import pytest
import torch

from motioncraft.generation import MotionCraft
from motioncraft.models.control_branch import ControlBranch
from motioncraft.plugins.registry import Registry
from motioncraft.testing.models import randomize, tiny_base_model
from motioncraft_trajectory.spec import NAME, SPEC


@pytest.fixture(scope="module")
def pipe() -> MotionCraft:
    base = tiny_base_model()
    branch = randomize(ControlBranch.for_modality(base.backbone, SPEC, cond_dim=16), seed=3)
    return MotionCraft(base, {NAME: branch}, registry=Registry.from_specs([SPEC]))


def test_a_csv_path_steers_generation_and_is_recorded(pipe, tmp_path):
    ahead = tmp_path / "ahead.csv"
    ahead.write_text("seconds,x,z\n0,0,0\n1.5,0,2\n", encoding="utf-8")
    left = tmp_path / "left.csv"
    left.write_text("seconds,x,z\n0,0,0\n1.5,2,0\n", encoding="utf-8")
    a = pipe.generate("a person walks", conditions={NAME: str(ahead)}, seed=0, steps=2)
    b = pipe.generate("a person walks", conditions={NAME: str(left)}, seed=0, steps=2)
    assert a.num_frames == 46  # the path's 1.5 s at 30 fps, its last sample included
    assert not torch.equal(a.data, b.data)
    inputs = json.loads(str(a.meta["generation"]))["conditions"]
    assert inputs[NAME]["path"] == str(ahead)
