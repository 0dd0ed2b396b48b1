import pytest
import torch

from motioncraft.errors import ConfigError, MotionCraftError
from motioncraft.testing.numerics import assert_close_ulps
from motioncraft.text.backends import (
    TEXT_BACKENDS,
    CLIPTextBackend,
    MiniLMBackend,
    build_text_backend,
    check_captions,
)

SHORT = "a person waves"
LONG = "a person walks forward slowly, then turns around and runs back to where they started"


def test_registry_maps_names_to_classes():
    assert TEXT_BACKENDS["minilm"] is MiniLMBackend and TEXT_BACKENDS["clip"] is CLIPTextBackend
    with pytest.raises(ConfigError, match="minilm, clip"):
        build_text_backend("bert")
    with pytest.raises(ConfigError, match="bad arguments"):
        build_text_backend("clip", weights="x")


def test_check_captions():
    assert check_captions("hello") == ["hello"]
    assert check_captions(["a", None]) == ["a", None]
    for bad in ([""], ["  \n"], ["ok", ""]):
        with pytest.raises(MotionCraftError, match="is empty"):
            check_captions(bad)
    with pytest.raises(ConfigError, match="must be a string or None"):
        check_captions(["ok", 3])


def test_minilm_loads_offline_and_gives_token_states(minilm):
    assert minilm.dim == 384 and minilm.max_length == 256
    states, mask = minilm([SHORT, LONG])
    assert states.shape[0] == 2 and states.shape[2] == 384 and states.shape[1] == mask.shape[1]
    assert mask.dtype == torch.bool
    n_short = len(minilm.tokenizer(SHORT)["input_ids"])
    assert mask[0].sum().item() == n_short and bool(mask[1].all())
    assert bool((states[0, n_short:] == 0).all()) and states[0, :n_short].abs().sum() > 0


def test_minilm_is_frozen_and_not_in_state_dicts(minilm):
    assert all(not p.requires_grad for p in minilm.parameters())
    minilm.train()
    assert not minilm.training and not minilm.model.training
    assert minilm.state_dict() == {}
    assert minilm.num_parameters() > 1_000_000
    states, _ = minilm([SHORT])
    assert not states.requires_grad


def test_padding_invariance(minilm):
    alone, mask_alone = minilm([SHORT])
    batch, mask_batch = minilm([LONG, SHORT])
    n = mask_alone[0].sum().item()
    assert batch.shape[1] > alone.shape[1]
    assert torch.equal(mask_batch[1, :n], mask_alone[0, :n]) and not mask_batch[1, n:].any()
    # The same caption in a batch with a longer one: the matmuls and attention softmaxes run on padded shapes,
    # which BLAS kernels sum in a shape- and CPU-dependent order. A 6-layer float32 transformer drifts a few ULPs
    # (here 3 ULPs at the largest state, ~5.4); 64 float32 ULPs of that largest state allow other CPUs, while
    # attending to padding would move the states by ~0.1.
    assert_close_ulps(batch[1, :n], alone[0, :n], ulps=64, scale=alone.abs().max())


def test_none_means_no_text(minilm):
    states, mask = minilm([None, SHORT, None])
    assert not mask[0].any() and not mask[2].any() and mask[1].any()
    assert bool((states[0] == 0).all())
    alone, _ = minilm([SHORT])
    # batched with empty rows: other shapes, other summation order (see test_padding_invariance)
    assert_close_ulps(states[1, : alone.shape[1]], alone[0], ulps=64, scale=alone.abs().max())
    states, mask = minilm([None, None])
    assert states.shape == (2, 1, 384) and not mask.any()


def test_empty_caption_is_an_error(minilm):
    with pytest.raises(MotionCraftError, match="caption 1 is empty"):
        minilm([SHORT, ""])


def test_truncation_warns_with_length_and_limit(minilm):
    caption = " ".join(["walk"] * 300)
    with pytest.warns(UserWarning, match=r"302 tokens, more than the 256-token window"):
        states, mask = minilm([caption])
    assert states.shape[1] == 256 and bool(mask.all())


def test_explicit_window(minilm):
    small = MiniLMBackend(max_length=8)
    assert small.max_length == 8 and small.spec()["max_length"] == 8
    with pytest.warns(UserWarning, match="8-token window"):
        states, _ = small([LONG])
    assert states.shape[1] == 8
    with pytest.raises(ConfigError, match="max_length"):
        MiniLMBackend(max_length=1000)
    assert small.identity != minilm.identity


def test_missing_model_directory_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="cannot load the MiniLM") as info:
        MiniLMBackend(path=tmp_path / "nothing")
    assert info.value.path == tmp_path / "nothing"


# ----------------------------------------------------------------------------- tiny CLIP
def test_tiny_clip_loads_from_a_directory(tiny_clip_dir):
    clip = CLIPTextBackend(tiny_clip_dir)
    assert clip.dim == 32 and clip.max_length == 77
    assert all(not p.requires_grad for p in clip.parameters()) and not clip.training
    states, mask = clip(["a person walks", None, "hi"])
    assert states.shape == (3, mask.shape[1], 32)
    assert not mask[1].any() and bool((states[1] == 0).all())
    assert mask[0].sum() > mask[2].sum() > 0


def test_tiny_clip_padding_invariance_and_truncation(tiny_clip_dir):
    clip = build_text_backend("clip", name_or_path=tiny_clip_dir)
    alone, m1 = clip(["hi"])
    batch, m2 = clip(["a person walks forward and turns", "hi"])
    n = m1[0].sum().item()
    # padded shapes sum in another order: float32 ULPs of the largest state (see test_padding_invariance)
    assert_close_ulps(batch[1, :n], alone[0, :n], ulps=64, scale=alone.abs().max())
    with pytest.warns(UserWarning, match="77-token window of the clip"):
        states, mask = clip([" ".join(["walks"] * 100)])
    assert states.shape[1] == 77


def test_tiny_clip_spec_rebuilds_the_same_backend(tiny_clip_dir):
    clip = CLIPTextBackend(tiny_clip_dir)
    spec = clip.spec()
    assert spec["name"] == "clip" and spec["local_files_only"] is True
    again = build_text_backend(**spec)
    assert again.identity == clip.identity
    torch.testing.assert_close(again(["a person walks"])[0], clip(["a person walks"])[0])


def test_clip_not_available_offline_is_a_config_error():
    with pytest.raises(ConfigError, match="not available offline"):
        CLIPTextBackend("motioncraft-tests/no-such-clip-model")
