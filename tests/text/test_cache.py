import pytest
import torch
from safetensors.torch import load_file

from motioncraft.errors import ConfigError
from motioncraft.testing.numerics import assert_close_ulps
from motioncraft.text.cache import TextFeatureCache


def test_repeated_caption_hits_the_cache(fake_backend):
    cache = TextFeatureCache(fake_backend, max_entries=8)
    first = cache(["a person walks", "hi"])
    second = cache(["hi", "a person walks", None])
    assert fake_backend.calls == [["a person walks"], ["hi"]]  # the second call hit the cache for both
    assert cache.hits == 2 and cache.misses == 2
    torch.testing.assert_close(second[0][1, :5], first[0][0, :5], rtol=0, atol=0)
    assert not second[1][2].any()


def test_cached_and_fresh_outputs_are_equal(fake_backend):
    cache = TextFeatureCache(fake_backend)
    captions = ["a person walks forward", None, "hi", "a person walks forward"]
    cache(captions)
    cached = cache(captions)
    fresh = fake_backend(captions)
    assert torch.equal(cached[0], fresh[0]) and torch.equal(cached[1], fresh[1])


def test_duplicates_in_a_batch_are_encoded_once_each_alone(fake_backend):
    TextFeatureCache(fake_backend)(["hi", "hi", None, "yo"])
    assert fake_backend.calls == [["hi"], ["yo"]]


def test_states_do_not_depend_on_the_other_new_captions(minilm):
    caption = "a person waves"
    alone = TextFeatureCache(minilm)([caption])[0][0]
    with_others = TextFeatureCache(minilm)(["someone jumps twice and then sits down slowly", caption])[0][1]
    assert torch.equal(with_others[: alone.shape[0]], alone)  # bit for bit: resumed runs reproduce


def test_cache_with_the_real_backend_matches_fresh_outputs(minilm):
    cache = TextFeatureCache(minilm)
    captions = ["a person waves", "someone jumps twice and then sits down", None]
    cache(captions)
    cached_states, cached_mask = cache(captions)
    fresh_states, fresh_mask = minilm(captions)
    assert torch.equal(cached_mask, fresh_mask)
    # the cache encodes each caption alone, the fresh call all three padded together: float32 matmuls on other
    # shapes sum in another order, a few ULPs of the largest state (see test_backends.test_padding_invariance)
    assert_close_ulps(cached_states, fresh_states, ulps=64, scale=fresh_states.abs().max())


def test_lru_is_bounded_by_count(fake_backend):
    cache = TextFeatureCache(fake_backend, max_entries=2)
    cache(["a"]), cache(["b"]), cache(["a"]), cache(["c"])  # "b" is the least recently used
    assert len(cache) == 2
    calls = len(fake_backend.calls)
    cache(["a"])
    assert len(fake_backend.calls) == calls
    cache(["b"])
    assert len(fake_backend.calls) == calls + 1


def test_disk_cache_survives_a_new_process(tmp_path, fake_backend, make_fake_backend):
    TextFeatureCache(fake_backend, directory=tmp_path)(["a person walks", "hi"])
    files = sorted(tmp_path.rglob("*.safetensors"))
    assert len(files) == 2 and not list(tmp_path.rglob("*.partial*"))
    stored = load_file(files[0])["states"]
    assert stored.dim() == 2 and stored.shape[1] == fake_backend.dim

    other = make_fake_backend()
    states, mask = TextFeatureCache(other, max_entries=0, directory=tmp_path)(["hi", "a person walks"])
    assert other.calls == []
    fresh = fake_backend(["hi", "a person walks"])
    assert torch.equal(states, fresh[0]) and torch.equal(mask, fresh[1])


def test_disk_entries_are_per_backend(tmp_path, make_fake_backend):
    TextFeatureCache(make_fake_backend(tag="a"), directory=tmp_path)(["hi"])
    other = make_fake_backend(tag="b")
    TextFeatureCache(other, directory=tmp_path)(["hi"])
    assert len(other.calls) == 1


def test_corrupt_disk_entry_is_recomputed(tmp_path, fake_backend, make_fake_backend):
    TextFeatureCache(fake_backend, directory=tmp_path)(["hi"])
    (path,) = tmp_path.rglob("*.safetensors")
    path.write_bytes(b"not a safetensors file")
    backend = make_fake_backend()
    with pytest.warns(UserWarning, match="unreadable text cache entry"):
        states, _ = TextFeatureCache(backend, directory=tmp_path)(["hi"])
    assert len(backend.calls) == 1
    assert torch.equal(states[0], backend.row("hi"))
    assert torch.equal(load_file(path)["states"], backend.row("hi"))  # rewritten


def test_bad_cache_arguments(tmp_path, fake_backend):
    (tmp_path / "file").write_text("x")
    with pytest.raises(ConfigError, match="is a file"):
        TextFeatureCache(fake_backend, directory=tmp_path / "file")
    with pytest.raises(ConfigError, match="cache size"):
        TextFeatureCache(fake_backend, max_entries=-1)
