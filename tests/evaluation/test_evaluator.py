from __future__ import annotations

import json

import pytest
import torch

from motioncraft.errors import ConfigError, InputFileError, OutputExistsError
from motioncraft.evaluation.evaluator import (
    DatasetId,
    dataset_id,
    layout_id,
    load_evaluator,
    read_evaluator_config,
    save_evaluator,
)
from motioncraft.motion.layout import FRAME_DIM

from .conftest import FakeBackend, clip_batch, tiny_evaluator, write_dataset


def test_encoders_give_unit_retrieval_embeddings_of_the_latent_size():
    torch.manual_seed(0)
    model = tiny_evaluator().eval()
    batch = clip_batch(num=3)
    with torch.no_grad():
        m = model.encode_motion(batch["motion"], batch["frame_mask"], batch["present"])
        t = model.encode_text(batch["caption"])
        mu, logvar = model.motion_distribution(batch["motion"], batch["frame_mask"], batch["present"])
        decoded = model.decode(mu, batch["frame_mask"])
    assert m.shape == t.shape == logvar.shape == (3, 16)
    assert torch.allclose(m.norm(dim=-1), torch.ones(3)) and torch.allclose(t.norm(dim=-1), torch.ones(3))
    assert decoded.shape == (3, 24, FRAME_DIM)
    assert (decoded[-1, -5:] == 0).all() and (decoded[0] != 0).any()
    raw = tiny_evaluator(unit_embeddings=False).eval()
    assert not torch.allclose(raw.encode_text(batch["caption"]).norm(dim=-1), torch.ones(3))


def test_absent_values_and_padded_frames_do_not_change_the_motion_embedding():
    model = tiny_evaluator().eval()
    batch = clip_batch(num=4)
    with torch.no_grad():
        before = model.encode_motion(batch["motion"], batch["frame_mask"], batch["present"])
        noisy = batch["motion"].clone()
        noisy[:, :, ~batch["present"][0]] = 50.0
        noisy[-1, -5:] = -30.0
        after = model.encode_motion(noisy, batch["frame_mask"], batch["present"])
        without_mask = model.encode_motion(noisy)
    assert torch.allclose(before, after, atol=1e-5)
    assert not torch.allclose(before, without_mask, atol=1e-3)


def test_raw_motions_are_normalised_with_the_evaluator_statistics():
    model = tiny_evaluator().eval()
    mean, std = torch.linspace(-1, 1, FRAME_DIM), torch.linspace(0.5, 2, FRAME_DIM)
    model.set_statistics(mean, std)
    batch = clip_batch(num=2)
    raw = batch["motion"] * std + mean
    with torch.no_grad():
        a = model.encode_motion(batch["motion"], batch["frame_mask"], batch["present"])
        b = model.encode_raw_motion(raw, batch["frame_mask"], batch["present"])
    assert torch.allclose(a, b, atol=1e-5)
    with pytest.raises(ValueError, match="positive std"):
        model.set_statistics(mean, torch.zeros(FRAME_DIM))


def test_captions_must_be_text():
    model = tiny_evaluator()
    with pytest.raises(ConfigError, match="caption 1 must be a non-empty string"):
        model.encode_text(["a person walks", "  "])


def test_save_load_round_trip_keeps_embeddings_checksum_and_dataset(tmp_path, fake_text):
    model = tiny_evaluator().eval()
    model.set_statistics(torch.full((FRAME_DIM,), 0.1), torch.full((FRAME_DIM,), 2.0))
    model.trained_on = DatasetId("tiny", "0123456789abcdef")
    folder = save_evaluator(model, tmp_path / "evaluator")
    _, config = read_evaluator_config(folder)
    assert config["layout"] == {"frame_dim": FRAME_DIM, "id": layout_id()}
    assert config["dataset"] == {"name": "tiny", "fingerprint": "0123456789abcdef"}
    assert config["checksum"] == model.checksum
    loaded = load_evaluator(folder, dataset=DatasetId("tiny", "0123456789abcdef"))
    batch = clip_batch(num=3)
    with torch.no_grad():
        assert torch.allclose(model.encode_text(batch["caption"]), loaded.encode_text(batch["caption"]))
        assert torch.allclose(
            model.encode_motion(batch["motion"], batch["frame_mask"], batch["present"]),
            loaded.encode_motion(batch["motion"], batch["frame_mask"], batch["present"]),
        )
    assert loaded.checksum == model.checksum and loaded.trained_on == model.trained_on
    assert model.checksum in loaded.describe() and "tiny" in loaded.describe()
    with pytest.raises(OutputExistsError, match="already holds an evaluator"):
        save_evaluator(model, folder)
    save_evaluator(model, folder, overwrite=True)


def test_a_shared_backend_must_be_the_recorded_one(tmp_path):
    folder = save_evaluator(tiny_evaluator(), tmp_path / "evaluator")
    assert load_evaluator(folder, text_backend=FakeBackend()).config()["latent_dim"] == 16
    with pytest.raises(ConfigError, match="not the one the evaluator was trained with"):
        load_evaluator(folder, text_backend=FakeBackend(dim=8))


def _edit_config(folder, **changes) -> None:
    path = folder / "config.json"
    config = json.loads(path.read_text())
    config.update(changes)
    path.write_text(json.dumps(config))


def test_another_layout_is_a_config_error(tmp_path, fake_text):
    folder = save_evaluator(tiny_evaluator(), tmp_path / "evaluator")
    _edit_config(folder, layout={"frame_dim": 263, "id": "humanml3d-263-abc"})
    with pytest.raises(ConfigError, match="another motion layout.*retrain"):
        load_evaluator(folder)


def test_another_dataset_is_a_config_error(tmp_path, fake_text):
    model = tiny_evaluator()
    data = write_dataset(tmp_path / "data-a", train=3, val=1)
    other = write_dataset(tmp_path / "data-b", train=3, val=1, name="other")
    model.trained_on = dataset_id(data)
    folder = save_evaluator(model, tmp_path / "evaluator")
    assert load_evaluator(folder, dataset=data).trained_on.name == "tiny-eval"
    with pytest.raises(ConfigError, match="trained on 'tiny-eval'.*not on the data being scored, 'other'"):
        load_evaluator(folder, dataset=other)
    _edit_config(folder, dataset=None)
    with pytest.raises(ConfigError, match="unrecorded dataset"):
        load_evaluator(folder, dataset=data)


def test_dataset_fingerprints_ignore_build_time_but_not_content(tmp_path):
    a = dataset_id(write_dataset(tmp_path / "a", train=3, val=1))
    again = dataset_id(write_dataset(tmp_path / "again", train=3, val=1))
    bigger = dataset_id(write_dataset(tmp_path / "bigger", train=4, val=1))
    assert a == again and a.fingerprint != bigger.fingerprint
    both = dataset_id([tmp_path / "a", tmp_path / "bigger"])
    assert both.name == "tiny-eval+tiny-eval" and both.fingerprint not in (a.fingerprint, bigger.fingerprint)


def test_corrupt_or_foreign_folders_are_input_errors(tmp_path, fake_text):
    with pytest.raises(InputFileError, match="evaluator not found"):
        load_evaluator(tmp_path / "missing")
    folder = save_evaluator(tiny_evaluator(), tmp_path / "evaluator")
    _edit_config(folder, checksum="0000000000000000")
    with pytest.raises(InputFileError, match="do not match the checksum"):
        load_evaluator(folder)
    (folder / "model.safetensors").write_bytes(b"not safetensors")
    with pytest.raises(InputFileError, match="cannot read weights"):
        load_evaluator(folder)
    _edit_config(folder, format="motioncraft.text_to_motion")
    with pytest.raises(InputFileError, match="not a MotionCraft evaluator config"):
        load_evaluator(folder)
    small = save_evaluator(tiny_evaluator(latent_dim=8), tmp_path / "small")
    (folder / "model.safetensors").write_bytes((small / "model.safetensors").read_bytes())
    _edit_config(folder, format="motioncraft.evaluator")
    with pytest.raises(InputFileError, match="do not fit this model's size"):
        load_evaluator(folder)
