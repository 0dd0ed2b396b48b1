from __future__ import annotations

import json

import pytest

from motioncraft.errors import ConfigError
from motioncraft.models import PAPER_PARAMETERS, SIZES, BackboneConfig, clip_text_stack_parameters


def test_defaults_are_the_papers_tiny_model() -> None:
    c = BackboneConfig()
    assert (c.num_layers, c.part_dim, c.ff_dim) == (4, 64, 256)
    assert c.latent_dim == 12 * 64
    assert c.static_graph_init == "identity" and c.moe_placement == "last"
    assert BackboneConfig.named("tiny") == c


@pytest.mark.parametrize("size", list(SIZES))
def test_named_sizes(size: str) -> None:
    layers, dim = SIZES[size]
    c = BackboneConfig.named(size)
    assert (c.num_layers, c.part_dim, c.ff_dim) == (layers, dim, 4 * dim)
    assert size in PAPER_PARAMETERS


def test_named_with_overrides_and_unknown_size() -> None:
    c = BackboneConfig.named("medium", dynamic_graph=False)
    assert c.num_layers == 8 and c.part_dim == 128 and not c.dynamic_graph
    with pytest.raises(ConfigError, match="unknown backbone size 'huge'.*tiny"):
        BackboneConfig.named("huge")


def test_json_round_trip_of_a_non_default_config() -> None:
    c = BackboneConfig.named(
        "small-deep", temporal_patch=4, static_graph_init="random_softmax", moe_placement="every", top_k=1
    )
    text = c.to_json()
    assert json.loads(text)["temporal_patch"] == 4
    back = BackboneConfig.from_json(text)
    assert back == c and back is not c


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"part_dim": 30, "num_heads": 4}, "not divisible"),
        ({"moe_placement": "first"}, "moe_placement must be one of last, every, none"),
        ({"static_graph_init": "zeros"}, "static_graph_init"),
        ({"top_k": 3, "num_experts": 2}, "top_k"),
        ({"temporal_patch": 0}, "temporal_patch must be >= 1"),
        ({"dropout": 1.5}, "dropout"),
        ({"static_graph": 1}, "static_graph must be true or false"),
        ({"num_layers": True}, "num_layers must be an integer"),
        ({"num_layers": "4"}, "num_layers must be an integer"),
    ],
)
def test_invalid_values_raise_config_error(changes: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        BackboneConfig().replace(**changes)


def test_unknown_keys_and_bad_json_name_the_source() -> None:
    with pytest.raises(ConfigError, match="unknown backbone config key.*layers.*valid keys") as info:
        BackboneConfig.from_dict({"layers": 4}, source="run/config.json")
    assert str(info.value).startswith("run/config.json: ")
    with pytest.raises(ConfigError, match="not valid JSON"):
        BackboneConfig.from_json("{num_layers: 4", source="cfg.json")
    with pytest.raises(ConfigError, match="must be a mapping"):
        BackboneConfig.from_json("[1, 2]")


def test_clip_text_stack_estimate_is_about_63m_plus_the_trainable_layers() -> None:
    clip_only = clip_text_stack_parameters(extra_layers=0) - (512 * 512 + 512)
    assert 62e6 < clip_only < 64e6  # CLIP ViT-B/32 text tower
    assert clip_text_stack_parameters() - clip_only > 6e6  # linear + 2 layers of width 512
