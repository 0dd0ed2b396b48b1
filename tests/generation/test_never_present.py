"""Values the training data never had are pinned to neutral while sampling and written as neutral zeros."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import motioncraft
from motioncraft.checkpoints import save_model
from motioncraft.diffusion.ddim import DDIMSampler
from motioncraft.export import export_motion
from motioncraft.motion.layout import FRAME_DIM, SLICES
from motioncraft.testing.models import tiny_base_model

#: a HumanML3D-like model: no jaw, no face (expression and shape)
ABSENT = ("pose_jaw", "face_expr", "face_shape")


def _present() -> torch.Tensor:
    present = torch.ones(FRAME_DIM, dtype=torch.bool)
    for name in ABSENT:
        present[SLICES[name]] = False
    return present


@pytest.fixture(scope="module")
def faceless_model(tmp_path_factory):
    """A randomised tiny model whose statistics say it never saw a jaw or a face (mean 0, std 1 there)."""
    model = tiny_base_model(seed=3)
    present = _present()
    mean = torch.where(present, torch.linspace(-0.2, 0.2, FRAME_DIM), torch.zeros(()))
    std = torch.where(present, torch.linspace(0.3, 0.9, FRAME_DIM), torch.ones(()))
    model.set_statistics(mean, std, present)
    folder = tmp_path_factory.mktemp("faceless") / "model"
    return save_model(model, folder, extra={"diffusion": {"num_steps": 1000, "beta_start": 1e-4, "beta_end": 0.02}})


def test_the_prediction_is_neutral_on_never_present_values_at_every_step(faceless_model, monkeypatch):
    seen: list[torch.Tensor] = []
    step = DDIMSampler.step

    def spy(self, x_t, x0, index, generator):
        seen.append(x0.clone())
        return step(self, x_t, x0, index, generator)

    monkeypatch.setattr(DDIMSampler, "step", spy)
    pipe = motioncraft.load(faceless_model, device="cpu")
    pipe.generate("a person waves", seconds=1.0, steps=5, seed=0)
    absent = ~_present()
    assert len(seen) == 5
    for x0 in seen:
        assert torch.equal(x0[..., absent], torch.zeros_like(x0[..., absent]))
        assert x0[..., ~absent].abs().sum() > 0  # the rest is the model's


def test_generated_never_present_values_are_exactly_zero(faceless_model):
    # on 7fcffa7 the untrained jaw/face outputs were fed back and written: noise of std ~0.4
    pipe = motioncraft.load(faceless_model, device="cpu")
    for options in ({"sampler": "ddim"}, {"sampler": "ddpm"}, {"window": 24, "overlap": 8}):
        motion = pipe.generate("a person waves", seconds=2.0, steps=4, seed=1, **options)
        absent = ~_present()
        assert torch.equal(motion.present, ~absent)
        assert torch.equal(motion.data[:, absent], torch.zeros(motion.num_frames, int(absent.sum())))
        assert motion.data[:, ~absent].std() > 0


def test_every_written_file_holds_neutral_zeros_and_the_mask(faceless_model, tmp_path):
    pipe = motioncraft.load(faceless_model, device="cpu")
    motion = pipe.generate("a person waves", seconds=1.0, steps=3, seed=2)
    present = _present().numpy()

    export_motion(motion, tmp_path / "m.npz", "mc")
    with np.load(tmp_path / "m.npz") as z:
        assert np.array_equal(z["present"], present)
        assert np.array_equal(z["motion"][:, ~present], np.zeros((motion.num_frames, int((~present).sum()))))
    export_motion(motion, tmp_path / "a.npz", "amass")
    with np.load(tmp_path / "a.npz") as z:
        assert np.array_equal(z["motioncraft_present"], present)
        assert np.array_equal(z["poses"][:, 66:69], np.zeros((motion.num_frames, 3)))
        assert np.array_equal(z["pose_jaw"], np.zeros((motion.num_frames, 3)))
    export_motion(motion, tmp_path / "b.npz", "beat2")
    with np.load(tmp_path / "b.npz") as z:
        assert np.array_equal(z["motioncraft_present"], present)
        assert np.array_equal(z["poses"][:, 66:69], np.zeros((motion.num_frames, 3)))
        assert np.array_equal(z["expressions"], np.zeros((motion.num_frames, 100)))

    pytest.importorskip("bvhio")
    from motioncraft.export import read_bvh

    export_motion(motion, tmp_path / "m.bvh")
    bvh = read_bvh(tmp_path / "m.bvh")
    jaw = bvh.skeleton.names.index("jaw")
    assert np.array_equal(bvh.rotations[:, jaw], np.broadcast_to(np.eye(3), (motion.num_frames, 3, 3)))
