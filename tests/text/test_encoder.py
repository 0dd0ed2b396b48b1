import pytest
import torch

from motioncraft.errors import ConfigError
from motioncraft.testing.numerics import assert_close_ulps
from motioncraft.text.encoder import TextCondition, TextEncoder


def make(backend, **kwargs):
    torch.manual_seed(0)
    return TextEncoder(backend, width=16, num_heads=2, ff_dim=32, cache_size=0, **kwargs)


def test_output_shapes_and_zero_padding(fake_backend):
    enc = make(fake_backend)
    cond = enc(["a person walks forward", None, "hi"])
    assert isinstance(cond, TextCondition)
    assert cond.tokens.shape == (3, 6, 16) and cond.mask.shape == (3, 6)
    assert cond.mask.sum(1).tolist() == [6, 0, 3]
    assert bool((cond.tokens[~cond.mask] == 0).all())
    assert torch.isfinite(cond.tokens).all() and cond.tokens[cond.mask].abs().sum() > 0


def test_all_rows_without_text_give_zeros_not_nan(fake_backend):
    enc = make(fake_backend)
    cond = enc([None, None])
    assert cond.tokens.shape == (2, 1, 16) and not cond.mask.any()
    assert bool((cond.tokens == 0).all())


def test_only_projection_and_layers_are_trained_and_saved(fake_backend):
    enc = make(fake_backend)
    cond = enc(["a person walks", "hi"])
    cond.tokens.sum().backward()
    assert enc.proj.weight.grad is not None and enc.proj.weight.grad.abs().sum() > 0
    assert all(p.grad is not None for p in enc.layers.parameters())
    trainable = {n for n, p in enc.named_parameters() if p.requires_grad}
    assert trainable and all(not n.startswith("backend.") for n in trainable)


def test_frozen_backend_is_excluded_from_the_state_dict(minilm):
    enc = TextEncoder(minilm, width=32, num_heads=4, ff_dim=64, cache_size=0)
    keys = enc.state_dict().keys()
    assert keys and not any(k.startswith("backend.") for k in keys)
    before = {k: v.clone() for k, v in minilm.model.state_dict().items()}
    other = TextEncoder(minilm, width=32, num_heads=4, ff_dim=64, cache_size=0)
    missing_unexpected = other.load_state_dict(enc.state_dict(), strict=True)
    assert not missing_unexpected.missing_keys and not missing_unexpected.unexpected_keys
    enc.eval(), other.eval()
    torch.testing.assert_close(other(["a man jumps"]).tokens, enc(["a man jumps"]).tokens)
    after = minilm.model.state_dict()
    assert all(torch.equal(before[k], after[k]) for k in before)


def test_padding_invariance_of_the_encoder(minilm):
    enc = TextEncoder(minilm, width=32, num_heads=4, ff_dim=64, cache_size=0).eval()
    alone = enc(["a person waves"])
    batch = enc(["a person walks forward, turns around and walks back to the start", "a person waves"])
    n = alone.mask[0].sum().item()
    # padded shapes: the backend's and the encoder's float32 matmuls sum in a shape- and CPU-dependent order;
    # 64 ULPs of the largest token value (attending to padding would move tokens by ~0.1)
    assert_close_ulps(batch.tokens[1, :n], alone.tokens[0, :n], ulps=64, scale=alone.tokens.abs().max())
    assert bool((batch.tokens[1, n:] == 0).all())


def test_config_rebuilds_the_encoder(minilm):
    enc = TextEncoder(minilm, width=32, num_heads=4, ff_dim=64, cache_size=0)
    config = enc.config()
    assert config["backend"]["name"] == "minilm" and config["width"] == 32
    again = TextEncoder.from_config(config, cache_size=0)
    again.load_state_dict(enc.state_dict())
    enc.eval(), again.eval()
    torch.testing.assert_close(again(["a man jumps"]).tokens, enc(["a man jumps"]).tokens)


def test_encoder_uses_a_cache_when_asked(fake_backend):
    enc = TextEncoder(fake_backend, width=16, num_heads=2, ff_dim=32, cache_size=8)
    enc(["a person walks"])
    enc(["a person walks"])
    assert len(fake_backend.calls) == 1 and enc.cache.hits == 1


@pytest.mark.parametrize("kwargs", [{"width": 10, "num_heads": 4}, {"dropout": 1.5}, {"num_layers": -1}])
def test_bad_sizes(fake_backend, kwargs):
    with pytest.raises(ConfigError):
        TextEncoder(fake_backend, **kwargs)


def test_unknown_backend_name():
    with pytest.raises(ConfigError, match="unknown text backend"):
        TextEncoder("gpt")


def test_text_condition_helpers():
    tokens = torch.ones(2, 3, 4)
    mask = torch.tensor([[True, True, False], [True, False, False]])
    cond = TextCondition(tokens, mask)
    tiled = cond.repeat(3)
    assert tiled.tokens.shape == (6, 3, 4) and torch.equal(tiled.mask[2:4], mask)
    dropped = cond.where(torch.tensor([False, True]))
    assert not dropped.mask[0].any() and bool((dropped.tokens[0] == 0).all())
    assert (
        torch.equal(dropped.mask[1], mask[1]) and dropped.tokens[1, 0].eq(1).all() and dropped.tokens[1, 1:].eq(0).all()
    )
    assert len(cond) == 2
    with pytest.raises(ValueError):
        TextCondition(tokens, mask.float())
    with pytest.raises(ValueError):
        cond.where(torch.tensor([True]))


def test_the_sentence_token_is_the_mean_of_the_valid_frozen_states(fake_backend):
    enc = make(fake_backend, sentence_token=True, num_layers=0)  # no layers: each token is proj + norm of its state
    captions = ["a person walks forward", None, "hi"]
    states, mask = enc.frozen_features(captions)
    cond = enc(captions)
    assert cond.tokens.shape == (3, 7, 16) and cond.mask[:, 0].tolist() == [True, False, True]
    torch.testing.assert_close(cond.mask[:, 1:], mask)
    mean = (states * mask[..., None]).sum(1) / mask.sum(1, keepdim=True).clamp(min=1)
    expected = enc.norm(enc.proj(mean))
    torch.testing.assert_close(cond.tokens[[0, 2], 0], expected[[0, 2]])
    assert bool((cond.tokens[1] == 0).all())  # a row without text stays empty
    torch.testing.assert_close(cond.tokens[:, 1:], make(fake_backend, num_layers=0)(captions).tokens)


def test_the_sentence_token_is_recorded_only_when_set(minilm):
    plain = TextEncoder(minilm, width=32, num_heads=4, ff_dim=64, cache_size=0)
    assert "sentence_token" not in plain.config()  # configs written before the option rebuild unchanged
    enc = TextEncoder(minilm, width=32, num_heads=4, ff_dim=64, cache_size=0, sentence_token=True)
    again = TextEncoder.from_config(enc.config(), cache_size=0)
    assert again.sentence_token
    again.load_state_dict(enc.state_dict())
    enc.eval(), again.eval()
    torch.testing.assert_close(again(["a man jumps"]).tokens, enc(["a man jumps"]).tokens)
    assert enc(["a man jumps"]).tokens.shape[1] == plain(["a man jumps"]).tokens.shape[1] + 1
