"""A BERT-family encoder (all-MiniLM-L6-v2) run with torch's own layers, and its fast tokenizer.

Why not ``transformers.BertModel``: importing transformers' model stack pulls in ``torch.distributed.tensor``,
``torch._dynamo``, sympy and scipy, ≈ 1.5 s of a cold ``motioncraft generate`` on a 2-core CPU — a sixth of
the real-time budget for 10 s of motion. BERT's layer *is* :class:`torch.nn.TransformerEncoderLayer` in
post-norm form with GELU, so the encoder here is the checkpoint's weights (read with ``safetensors``) mapped
onto torch's layers, and tokenisation is the checkpoint's ``tokenizer.json`` run by Hugging Face's
``tokenizers`` library (the engine behind ``BertTokenizerFast``). ``tests/text/test_bert.py`` checks both
against transformers on the bundled model.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from motioncraft.errors import ConfigError

__all__ = ["BertConfig", "BertEncoder", "FastTokenizer", "load_bert"]


@dataclass(frozen=True)
class BertConfig:
    """The fields of a Hugging Face ``config.json`` (``model_type: bert``) that shape the encoder."""

    vocab_size: int
    hidden_size: int
    num_hidden_layers: int
    num_attention_heads: int
    intermediate_size: int
    max_position_embeddings: int
    type_vocab_size: int = 2
    layer_norm_eps: float = 1e-12

    @classmethod
    def from_file(cls, path: Path) -> BertConfig:
        try:
            raw = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise ConfigError(f"cannot read the encoder config: {exc}", path=path) from None
        if not isinstance(raw, dict) or raw.get("model_type") != "bert":
            raise ConfigError("not a BERT config (model_type must be 'bert')", path=path)
        # only the plain architecture is mapped onto torch's layers; anything else would load silently wrong
        unsupported = {
            k: raw.get(k)
            for k, ok in (("hidden_act", "gelu"), ("position_embedding_type", "absolute"))
            if raw.get(k, ok) != ok
        }
        if unsupported:
            raise ConfigError(f"unsupported BERT variant: {unsupported}", path=path)
        try:
            return cls(**{f: raw[f] for f in cls.__dataclass_fields__ if f in raw})
        except TypeError as exc:
            raise ConfigError(f"incomplete BERT config: {exc}", path=path) from None


def _embedding(rows: int, dim: int, initialise: bool) -> nn.Embedding:
    # drawing the 30522-row word table's normal init is about half of the encoder's build time
    return nn.Embedding(rows, dim) if initialise else nn.Embedding(rows, dim, _weight=torch.empty(rows, dim))


class BertEncoder(nn.Module):
    """BERT's embeddings and post-norm encoder layers: ``(N, L)`` ids and mask → ``(N, L, hidden)`` states.

    ``initialise=False`` leaves the embedding tables uninitialised, for a build whose weights are loaded next.
    """

    def __init__(self, config: BertConfig, *, initialise: bool = True) -> None:
        super().__init__()
        if config.hidden_size % config.num_attention_heads:
            raise ConfigError(
                f"hidden_size {config.hidden_size} is not divisible by {config.num_attention_heads} heads"
            )
        self.config = config
        self.word_embeddings, self.position_embeddings, self.token_type_embeddings = (
            _embedding(rows, config.hidden_size, initialise)
            for rows in (config.vocab_size, config.max_position_embeddings, config.type_vocab_size)
        )
        self.embedding_norm = nn.LayerNorm(config.hidden_size, eps=config.layer_norm_eps)
        self.layers = nn.ModuleList(
            nn.TransformerEncoderLayer(
                config.hidden_size,
                config.num_attention_heads,
                config.intermediate_size,
                dropout=0.0,
                activation="gelu",
                layer_norm_eps=config.layer_norm_eps,
                batch_first=True,
                norm_first=False,
            )
            for _ in range(config.num_hidden_layers)
        )

    def forward(self, input_ids: Tensor, attention_mask: Tensor) -> Tensor:
        positions = torch.arange(input_ids.shape[1], device=input_ids.device)
        x = self.word_embeddings(input_ids) + self.position_embeddings(positions)
        x = self.embedding_norm(x + self.token_type_embeddings.weight[0])
        padding = ~attention_mask.bool()
        for layer in self.layers:
            x = layer(x, src_key_padding_mask=padding)
        return x

    def load_hf_state_dict(self, weights: dict[str, Tensor], *, source: Path | str = "") -> None:
        """Load a Hugging Face ``BertModel`` state dict (optionally ``bert.``-prefixed; the pooler is ignored)."""
        prefix = "bert." if any(k.startswith("bert.") for k in weights) else ""
        get = _Weights(weights, prefix, source)
        own: dict[str, Tensor] = {
            "word_embeddings.weight": get("embeddings.word_embeddings.weight"),
            "position_embeddings.weight": get("embeddings.position_embeddings.weight"),
            "token_type_embeddings.weight": get("embeddings.token_type_embeddings.weight"),
            "embedding_norm.weight": get("embeddings.LayerNorm.weight"),
            "embedding_norm.bias": get("embeddings.LayerNorm.bias"),
        }
        for i in range(len(self.layers)):
            hf, me = f"encoder.layer.{i}.", f"layers.{i}."
            for kind in ("weight", "bias"):
                own[f"{me}self_attn.in_proj_{kind}"] = torch.cat(
                    [get(f"{hf}attention.self.{qkv}.{kind}") for qkv in ("query", "key", "value")]
                )
                own[f"{me}self_attn.out_proj.{kind}"] = get(f"{hf}attention.output.dense.{kind}")
                own[f"{me}norm1.{kind}"] = get(f"{hf}attention.output.LayerNorm.{kind}")
                own[f"{me}linear1.{kind}"] = get(f"{hf}intermediate.dense.{kind}")
                own[f"{me}linear2.{kind}"] = get(f"{hf}output.dense.{kind}")
                own[f"{me}norm2.{kind}"] = get(f"{hf}output.LayerNorm.{kind}")
        expected = self.state_dict()
        wrong = [k for k, v in own.items() if v.shape != expected[k].shape]
        if wrong:
            k = wrong[0]
            raise ConfigError(
                f"weight {k} has shape {tuple(own[k].shape)}, the config implies {tuple(expected[k].shape)}",
                path=source or None,
            )
        self.load_state_dict(own, strict=True)


class _Weights:
    def __init__(self, weights: dict[str, Tensor], prefix: str, source: Path | str) -> None:
        self.weights, self.prefix, self.source = weights, prefix, source

    def __call__(self, key: str) -> Tensor:
        try:
            return self.weights[self.prefix + key]
        except KeyError:
            raise ConfigError(f"the checkpoint has no weight {self.prefix + key}", path=self.source or None) from None


class FastTokenizer:
    """``tokenizer.json`` through the ``tokenizers`` library, called like a transformers fast tokenizer.

    ``tokenizer(texts, padding=True, truncation=True, max_length=N, return_tensors="pt")`` gives
    ``{"input_ids", "attention_mask"}`` (tensors, or lists of lists without ``return_tensors``); special
    tokens (``[CLS] … [SEP]``) are added by the file's post-processor and count towards ``max_length``.
    """

    def __init__(self, path: Path, model_max_length: int) -> None:
        from tokenizers import Tokenizer

        try:
            self._tokenizer = Tokenizer.from_file(str(path))
        except Exception as exc:  # the Rust library raises its own exception type
            raise ConfigError(f"cannot read the tokenizer: {exc}", path=path) from None
        self._pad_id = self._tokenizer.token_to_id("[PAD]") or 0
        self.model_max_length = int(model_max_length)

    def __call__(
        self,
        texts: str | Sequence[str],
        *,
        padding: bool = False,
        truncation: bool = False,
        max_length: int | None = None,
        return_tensors: str | None = None,
        verbose: bool = True,
    ) -> dict[str, Any]:
        single = isinstance(texts, str)
        tok = self._tokenizer
        # the file carries the training-time settings (pad/truncate to 128); each call sets its own
        tok.no_padding()
        tok.no_truncation()
        if truncation:
            tok.enable_truncation(int(max_length or self.model_max_length))
        if padding:
            tok.enable_padding(pad_id=self._pad_id, pad_token="[PAD]")
        encodings = tok.encode_batch([texts] if single else list(texts))
        ids = [e.ids for e in encodings]
        mask = [e.attention_mask for e in encodings]
        if return_tensors == "pt":
            return {"input_ids": torch.tensor(ids, dtype=torch.long), "attention_mask": torch.tensor(mask)}
        if return_tensors is not None:
            raise ValueError(f"return_tensors must be 'pt' or None, got {return_tensors!r}")
        return {"input_ids": ids[0] if single else ids, "attention_mask": mask[0] if single else mask}


def load_bert(model_dir: Path) -> tuple[FastTokenizer, BertEncoder]:
    """The tokenizer and encoder of a Hugging Face BERT folder (``config.json``, ``model.safetensors``,
    ``tokenizer.json``; ``tokenizer_config.json`` for the tokenizer's window)."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    model_dir = Path(model_dir)
    if not model_dir.is_dir():
        raise ConfigError("the text encoder folder does not exist", path=model_dir)
    config = BertConfig.from_file(model_dir / "config.json")
    weights_file = model_dir / "model.safetensors"
    try:
        weights = load_file(str(weights_file))
    except (OSError, SafetensorError) as exc:
        raise ConfigError(f"cannot read the encoder weights: {exc}", path=weights_file) from None
    # built on the CPU and overwritten: a meta-device build (to_empty) would import torch._dynamo (≈ 1 s)
    encoder = BertEncoder(config, initialise=False)
    encoder.load_hf_state_dict(weights, source=weights_file)
    tokenizer = FastTokenizer(model_dir / "tokenizer.json", _tokenizer_window(model_dir, config))
    return tokenizer, encoder


def _tokenizer_window(model_dir: Path, config: BertConfig) -> int:
    try:
        raw = json.loads((model_dir / "tokenizer_config.json").read_text(encoding="utf-8"))
        value = raw.get("model_max_length")
    except (OSError, ValueError, AttributeError):
        value = None
    # transformers stores "no limit" as a huge float (1e30); the position table is the real bound then
    if isinstance(value, int | float) and 0 < value < math.inf and value < 1e9:
        return int(value)
    return config.max_position_embeddings
