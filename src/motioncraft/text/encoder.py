"""The text condition encoder: frozen backend → Linear → trainable Transformer layers (docs/design.md §3).

Only the projection and the transformer layers are trained and saved; the frozen backend is
rebuilt from :meth:`TextEncoder.config` (its registry name and arguments) when a model loads.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from motioncraft.errors import ConfigError
from motioncraft.text.backends import Captions, TextBackend, build_text_backend
from motioncraft.text.cache import TextFeatureCache


@dataclass(frozen=True)
class TextCondition:
    """Encoded text for the backbone: ``tokens (B, L, width)`` and ``mask (B, L)`` bool, True = valid.

    Invalid positions hold zeros; a row with no valid token is "no text" (unconditional).
    """

    tokens: Tensor
    mask: Tensor

    def __post_init__(self) -> None:
        if self.tokens.dim() != 3 or self.mask.shape != self.tokens.shape[:2] or self.mask.dtype != torch.bool:
            raise ValueError(
                f"TextCondition needs tokens (B, L, D) and a bool mask (B, L); got {tuple(self.tokens.shape)} "
                f"and {tuple(self.mask.shape)} {self.mask.dtype}"
            )

    def __len__(self) -> int:
        return self.tokens.shape[0]

    def to(self, device: torch.device | str) -> TextCondition:
        return TextCondition(self.tokens.to(device), self.mask.to(device))

    def repeat(self, times: int) -> TextCondition:
        """Tile the batch ``times`` times (set-major, as classifier-free guidance stacks its passes)."""
        return TextCondition(self.tokens.repeat(times, 1, 1), self.mask.repeat(times, 1))

    def where(self, active: Tensor) -> TextCondition:
        """Keep rows where ``active`` ``(B,)`` is True; the others become "no text"."""
        active = active.to(device=self.mask.device, dtype=torch.bool)
        if active.shape != (len(self),):
            raise ValueError(f"active must be ({len(self)},), got {tuple(active.shape)}")
        mask = self.mask & active[:, None]
        return TextCondition(self.tokens * mask[..., None].to(self.tokens.dtype), mask)


class TextEncoder(nn.Module):
    """``TextEncoder(captions) -> TextCondition``.

    ``backend`` is a :class:`TextBackend` or a registry name (``"minilm"``, ``"clip"``). The
    frozen outputs go through ``Linear(backend.dim, width)`` and ``num_layers`` transformer
    encoder layers (batch-first, GELU, key padding mask) and a final LayerNorm. ``sentence_token`` puts the
    masked mean of the frozen token states (the sentence embedding sentence-transformers models such as MiniLM
    are trained to make semantically smooth) in front of the tokens: paraphrases that share no word still
    share most of that token, where a model reading the tokens alone may key on single words. ``cache_size`` /
    ``cache_dir`` configure a :class:`TextFeatureCache` of the frozen outputs (``cache_size=0`` and
    no directory: no cache).
    """

    def __init__(
        self,
        backend: TextBackend | str = "minilm",
        width: int = 256,
        num_layers: int = 2,
        num_heads: int = 4,
        dropout: float = 0.1,
        ff_dim: int = 2048,
        sentence_token: bool = False,
        *,
        cache_size: int = 1024,
        cache_dir: str | Path | None = None,
    ) -> None:
        super().__init__()
        if isinstance(backend, str):
            backend = build_text_backend(backend)
        if width % num_heads:
            raise ConfigError(f"text width {width} must be divisible by the number of heads {num_heads}")
        if num_layers < 0 or not 0.0 <= dropout < 1.0:
            raise ConfigError(f"bad text encoder sizes: num_layers={num_layers}, dropout={dropout}")
        self.backend = backend
        self.width = width
        self._sizes = {
            "width": width,
            "num_layers": num_layers,
            "num_heads": num_heads,
            "dropout": dropout,
            "ff_dim": ff_dim,
        }
        self.sentence_token = bool(sentence_token)
        if self.sentence_token:  # recorded only when set: configs written before it rebuild unchanged
            self._sizes["sentence_token"] = True
        self.proj = nn.Linear(backend.dim, width)
        layer = nn.TransformerEncoderLayer(width, num_heads, ff_dim, dropout, activation="gelu", batch_first=True)
        self.layers = nn.TransformerEncoder(layer, num_layers, enable_nested_tensor=False) if num_layers else None
        self.norm = nn.LayerNorm(width)
        use_cache = cache_size > 0 or cache_dir is not None
        self.cache = TextFeatureCache(backend, cache_size, cache_dir) if use_cache else None

    def config(self) -> dict[str, Any]:
        """Everything needed to rebuild this module, the backend as its spec."""
        return {"backend": self.backend.spec(), **self._sizes}

    @classmethod
    def from_config(cls, config: dict[str, Any], **kwargs: Any) -> TextEncoder:
        """Rebuild from :meth:`config` (load the trained weights with ``load_state_dict`` afterwards)."""
        config = dict(config)
        spec = dict(config.pop("backend"))
        return cls(build_text_backend(spec.pop("name"), **spec), **config, **kwargs)

    def frozen_features(self, captions: str | Captions) -> tuple[Tensor, Tensor]:
        """Frozen backend outputs ``(B, L, D_frozen)`` and mask, through the cache when there is one."""
        return self.cache(captions) if self.cache is not None else self.backend(captions)

    def project(self, states: Tensor, mask: Tensor) -> TextCondition:
        """The trainable part: frozen states ``(B, L, D_frozen)`` + mask ``(B, L)`` → :class:`TextCondition`
        (``(B, L + 1, width)`` with the sentence token)."""
        if self.sentence_token:
            weights = mask[..., None].to(states.dtype)
            pooled = (states * weights).sum(1, keepdim=True) / weights.sum(1, keepdim=True).clamp(min=1.0)
            states = torch.cat([pooled, states], dim=1)
            mask = torch.cat([mask.any(dim=1, keepdim=True), mask], dim=1)
        x = self.proj(states.to(self.proj.weight.dtype))
        if self.layers is not None:
            # a row without any valid token would make attention all -inf (NaN): let it attend to
            # its first position; its output is zeroed below anyway
            empty = ~mask.any(dim=1)
            padding = ~mask
            padding[:, 0] &= ~empty
            x = self.layers(x, src_key_padding_mask=padding)
        x = self.norm(x) * mask[..., None].to(x.dtype)
        return TextCondition(x, mask)

    def forward(self, captions: str | Captions) -> TextCondition:
        states, mask = self.frozen_features(captions)
        return self.project(states, mask)
