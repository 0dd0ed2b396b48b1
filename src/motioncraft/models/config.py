"""The backbone configuration: a frozen dataclass of plain values, saved as JSON/YAML with a checkpoint.

The model is always rebuilt from this object, never unpickled. ``BackboneConfig.named(size)`` gives
the paper's model sizes (docs/design.md §3); keyword overrides change single fields.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, fields
from types import MappingProxyType
from typing import Any, Literal, get_args, get_origin, get_type_hints

from motioncraft.errors import ConfigError

#: The enumerated fields' types: a recipe with another value is refused by the CLI's parser (naming the
#: allowed ones), and :meth:`BackboneConfig.problems` checks configs built from Python or read from JSON.
MoePlacement = Literal["last", "every", "none"]
StaticGraphInit = Literal["identity", "random_softmax"]
PositionalEncoding = Literal["learned", "sinusoidal"]
#: the keys of :data:`SIZES`
SizeName = Literal["tiny", "small", "small-deep", "medium", "large"]

#: Accepted values of the enumerated fields.
MOE_PLACEMENTS: tuple[str, ...] = get_args(MoePlacement)
STATIC_GRAPH_INITS: tuple[str, ...] = get_args(StaticGraphInit)
POSITIONAL_ENCODINGS: tuple[str, ...] = get_args(PositionalEncoding)

#: Named sizes: (layers, part dim D_b). The feed-forward width is 4 x D_b (256 for Tiny, as in the paper).
SIZES: MappingProxyType[str, tuple[int, int]] = MappingProxyType(
    {
        "tiny": (4, 64),
        "small": (4, 128),
        "small-deep": (8, 64),
        "medium": (8, 128),
        "large": (16, 128),
    }
)

#: Parameter counts the paper reports (Tab. ablation), INCLUDING the text stack
#: (frozen CLIP ViT-B/32 text tower, a linear layer and 2 trainable transformer layers).
PAPER_PARAMETERS: MappingProxyType[str, int] = MappingProxyType(
    {
        "tiny": 77_000_000,
        "small": 130_000_000,
        "small-deep": 145_000_000,
        "medium": 250_000_000,
        "large": 478_000_000,
    }
)


@dataclass(frozen=True)
class BackboneConfig:
    """Everything needed to build a :class:`~motioncraft.models.backbone.MotionCraftBackbone`.

    Defaults follow the paper (Tiny: 4 MC-Attn layers, 12 parts x 64, FF 256, identity-initialised
    static graph, softmax temporal attention with text keys/values, one MoE after the last layer);
    where the paper is silent they follow the authors' code. Switches give the code's variants and the
    paper's ablations.
    """

    num_layers: int = 4
    #: D_b, the width of one body-part token (the latent is 12 x D_b)
    part_dim: int = 64
    ff_dim: int = 256
    #: heads of both the dynamic-graph and the temporal attention; 1 = the paper's formulas (one N x N
    #: graph A_d per frame, temporal scores scaled by sqrt(D_b)), and also the fastest on CPU
    num_heads: int = 1
    #: width of the text token states fed to the backbone (CLIP ViT-B/32: 512)
    text_dim: int = 512
    #: longest clip the learned positional table covers (authors' code: 196 frames, 6.5 s at 30 fps)
    max_frames: int = 196
    dropout: float = 0.0
    static_graph: bool = True
    dynamic_graph: bool = True
    #: join the text tokens into the temporal attention's keys/values (paper)
    temporal_text: bool = True
    #: frames merged into one token for temporal attention (paper's "temporal patching" ablation)
    temporal_patch: int = 1
    #: "identity" (paper) or "random_softmax" (authors' code: random init, row softmax)
    static_graph_init: StaticGraphInit = "identity"
    #: "last" (paper: one MoE refines the last layer's output), "every" (code: MoE in each layer), "none"
    moe_placement: MoePlacement = "last"
    num_experts: int = 16
    top_k: int = 2
    #: hidden width of each expert; 0 means ``ff_dim``
    moe_ff_dim: int = 0
    #: one feed-forward per body part (authors' code) instead of one shared by all parts
    part_ff: bool = True
    #: width of the timestep embedding; 0 means 4 x ``part_dim``
    time_dim: int = 0
    #: "learned" (authors' code; initialised to the sinusoidal table) or fixed "sinusoidal"
    positional: PositionalEncoding = "learned"
    #: also add the caption's pooled text state, projected, to the timestep embedding, so that every layer's
    #: stylization sees the sentence (as MotionDiffuse does; benchmarks/RESULTS.md,
    #: "The sentence in the timestep embedding", measures it); off = the paper's text path,
    #: the temporal attention's text keys/values alone
    text_in_time: bool = False

    def __post_init__(self) -> None:
        problems = self.problems()
        if problems:
            raise ConfigError("invalid BackboneConfig: " + "; ".join(problems))

    def problems(self) -> list[str]:
        """Everything wrong with this configuration, as readable sentences (empty when valid)."""
        out: list[str] = []
        for f in fields(self):
            value = getattr(self, f.name)
            expected = _FIELD_TYPES[f.name]
            # bool is an int subclass: keep the two apart so JSON `true` never becomes a width
            if expected is bool and not isinstance(value, bool):
                out.append(f"{f.name} must be true or false, got {value!r}")
            elif expected is int and (isinstance(value, bool) or not isinstance(value, int)):
                out.append(f"{f.name} must be an integer, got {value!r}")
            elif expected is float and (isinstance(value, bool) or not isinstance(value, int | float)):
                out.append(f"{f.name} must be a number, got {value!r}")
            elif expected is str and not isinstance(value, str):
                out.append(f"{f.name} must be a string, got {value!r}")
        if out:
            return out
        for name in ("num_layers", "part_dim", "ff_dim", "num_heads", "text_dim", "max_frames", "temporal_patch"):
            if getattr(self, name) < 1:
                out.append(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("moe_ff_dim", "time_dim"):
            if getattr(self, name) < 0:
                out.append(f"{name} must be >= 0 (0 = default), got {getattr(self, name)}")
        if self.num_heads >= 1 and self.part_dim % self.num_heads:
            out.append(f"part_dim {self.part_dim} is not divisible by num_heads {self.num_heads}")
        if not 0.0 <= self.dropout < 1.0:
            out.append(f"dropout must be in [0, 1), got {self.dropout}")
        for name, allowed in (
            ("moe_placement", MOE_PLACEMENTS),
            ("static_graph_init", STATIC_GRAPH_INITS),
            ("positional", POSITIONAL_ENCODINGS),
        ):
            if getattr(self, name) not in allowed:
                out.append(f"{name} must be one of {', '.join(allowed)}, got {getattr(self, name)!r}")
        if self.text_in_time and not self.temporal_text:
            out.append("text_in_time needs temporal_text: the pooled text state is taken from the text path")
        if self.moe_placement != "none":
            if self.num_experts < 1:
                out.append(f"num_experts must be >= 1, got {self.num_experts}")
            elif not 1 <= self.top_k <= self.num_experts:
                out.append(f"top_k must be in 1..num_experts ({self.num_experts}), got {self.top_k}")
        return out

    # -- derived values ------------------------------------------------------------------
    @property
    def latent_dim(self) -> int:
        """Width of one frame's latent, 12 x D_b."""
        from motioncraft.motion.layout import NUM_PARTS

        return NUM_PARTS * self.part_dim

    @property
    def expert_dim(self) -> int:
        return self.moe_ff_dim or self.ff_dim

    @property
    def time_embed_dim(self) -> int:
        return self.time_dim or 4 * self.part_dim

    # -- construction and serialisation ---------------------------------------------------
    @classmethod
    def named(cls, size: str, **overrides: Any) -> BackboneConfig:
        """The paper's size ``size`` (tiny, small, small-deep, medium, large) with optional field overrides."""
        if size not in SIZES:
            raise ConfigError(f"unknown backbone size {size!r}; expected one of {', '.join(SIZES)}")
        layers, dim = SIZES[size]
        base = {"num_layers": layers, "part_dim": dim, "ff_dim": 4 * dim}
        return cls.from_dict({**base, **overrides})

    def replace(self, **changes: Any) -> BackboneConfig:
        """A copy with some fields changed (validated)."""
        return self.from_dict({**self.to_dict(), **changes})

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str | None = None) -> BackboneConfig:
        """Build from a plain mapping, refusing unknown keys with the list of valid ones."""
        if not isinstance(data, dict):
            raise ConfigError(f"a backbone config must be a mapping, got {type(data).__name__}", path=source)
        unknown = sorted(set(data) - set(_FIELD_TYPES))
        if unknown:
            raise ConfigError(
                f"unknown backbone config key(s) {', '.join(unknown)}; valid keys: {', '.join(_FIELD_TYPES)}",
                path=source,
            )
        try:
            return cls(**data)
        except ConfigError as exc:
            raise ConfigError(exc.reason, path=source) from None

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    @classmethod
    def from_json(cls, text: str, *, source: str | None = None) -> BackboneConfig:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ConfigError(
                f"backbone config is not valid JSON ({exc.msg} at line {exc.lineno})", path=source
            ) from None
        return cls.from_dict(data, source=source)


#: each field's plain type (a Literal field holds a str)
_FIELD_TYPES: dict[str, type] = {
    name: str if get_origin(hint) is Literal else hint for name, hint in get_type_hints(BackboneConfig).items()
}


def clip_text_stack_parameters(
    vocab: int = 49_408,
    context: int = 77,
    width: int = 512,
    clip_layers: int = 12,
    extra_layers: int = 2,
    extra_ff: int = 2048,
) -> int:
    """Estimated parameters of the paper's text stack with CLIP ViT-B/32 text-tower dimensions.

    Frozen CLIP text tower (token + position embeddings, ``clip_layers`` transformer layers of MLP width
    4·width, final LayerNorm, text projection) + one linear layer + ``extra_layers`` trainable transformer
    encoder layers (feed-forward ``extra_ff``), all of width ``width``.
    """

    def layer(ff: int) -> int:
        attention = 4 * width * width + 4 * width
        mlp = 2 * width * ff + ff + width
        return attention + mlp + 2 * 2 * width  # + two LayerNorms

    clip = vocab * width + context * width + clip_layers * layer(4 * width) + 2 * width + width * width
    return clip + (width * width + width) + extra_layers * layer(extra_ff)
