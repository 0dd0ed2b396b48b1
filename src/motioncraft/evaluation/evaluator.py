"""The MC-Bench text–motion retrieval evaluator: a TEMOS/TMR-style VAE on the 322-value layout.

Three parts (docs/design.md §8; Petrovich et al.'s TEMOS and TMR, which the paper's OpenTMR evaluator follows):

* motion encoder: per frame, the normalised values with absent dims zeroed and the ``present`` mask itself
  (``2 × 322`` inputs) → Linear → two learned distribution tokens + sinusoidal positions → Transformer
  encoder → ``μ, log σ²`` of a ``latent_dim`` latent;
* text encoder: the frozen text backend (MiniLM by default, 384-d token states) → Linear → the same
  distribution-token Transformer → ``μ, log σ²``;
* motion decoder: the latent as the memory of a Transformer decoder whose queries are the frames'
  positions → Linear → ``(F, 322)``.

Retrieval uses the means ``μ``; with ``unit_embeddings`` (default) they are L2-normalised, so the Euclidean
distances of R-Precision / MM-Dist rank exactly as the cosine similarities the contrastive loss trains.
The evaluator carries the normalisation statistics of its training data and the identity of that dataset.

On disk it is a folder ``config.json`` + ``model.safetensors`` like a model bundle (:mod:`motioncraft.checkpoints`):
the config records the layout id, the dataset's name and manifest fingerprint and a checksum of the weights;
:meth:`TextMotionEvaluator.describe` gives the line to print with every result.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from motioncraft import __version__
from motioncraft.checkpoints.bundle import BUNDLE_CONFIG, BUNDLE_WEIGHTS, load_state_strict, state_fingerprint
from motioncraft.checkpoints.files import FolderFormat, read_json_config, read_weights, write_folder
from motioncraft.errors import ConfigError, InputFileError, OutputExistsError
from motioncraft.motion.layout import FRAME_DIM, PARTS, SLICES
from motioncraft.text.backends import TextBackend, build_text_backend
from motioncraft.text.encoder import TextEncoder

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "DatasetId",
    "TextMotionEvaluator",
    "dataset_id",
    "layout_id",
    "load_evaluator",
    "read_evaluator_config",
    "save_evaluator",
]

FORMAT = "motioncraft.evaluator"
FORMAT_VERSION = 1
EVALUATOR_FOLDER = FolderFormat(
    BUNDLE_CONFIG, BUNDLE_WEIGHTS, FORMAT, FORMAT_VERSION, noun="evaluator", short="evaluator", kind="evaluator"
)
#: manifest keys that identify a built dataset's content (not when or where it was built)
_MANIFEST_IDENTITY_KEYS = (
    "name",
    "fps",
    "frame_dim",
    "num_sequences",
    "total_frames",
    "counts",
    "modalities",
    "params",
)


# ------------------------------------------------------------------------------------------------ identities
def layout_id() -> str:
    """``mcbench-322-<hash>``: the frame layout (slices and body parts) a motion model or evaluator reads."""
    layout = {
        "frame_dim": FRAME_DIM,
        "slices": {k: [s.start, s.stop] for k, s in SLICES.items()},
        "parts": [[p.name, list(p.dims), list(p.joints)] for p in PARTS],
    }
    digest = hashlib.sha256(json.dumps(layout, sort_keys=True).encode()).hexdigest()[:12]
    return f"mcbench-{FRAME_DIM}-{digest}"


@dataclass(frozen=True)
class DatasetId:
    """Which built dataset (or union of datasets) an evaluator was trained on: name + manifest fingerprint."""

    name: str
    fingerprint: str

    def to_json(self) -> dict[str, str]:
        return {"name": self.name, "fingerprint": self.fingerprint}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> DatasetId:
        return cls(str(data["name"]), str(data["fingerprint"]))


def _manifest_fingerprint(manifest: Mapping[str, Any]) -> str:
    identity = {k: manifest.get(k) for k in _MANIFEST_IDENTITY_KEYS}
    return hashlib.sha256(json.dumps(identity, sort_keys=True, default=str).encode()).hexdigest()[:16]


def dataset_id(datasets: Any) -> DatasetId:
    """The :class:`DatasetId` of a :class:`~motioncraft.data.store.MotionStore`, a dataset folder, or a list of them.

    The fingerprint hashes the manifest's content fields (name, counts, modalities, build parameters, ...),
    not its build time or source paths, so rebuilding the same dataset keeps it.
    """
    from motioncraft.data.store import MotionStore

    items = list(datasets) if isinstance(datasets, list | tuple) else [datasets]
    if not items:
        raise ConfigError("dataset_id needs at least one dataset")
    stores = [d if isinstance(d, MotionStore) else MotionStore.open(d) for d in items]
    prints = [_manifest_fingerprint(s.manifest) for s in stores]
    if len(stores) == 1:
        return DatasetId(stores[0].name, prints[0])
    joined = hashlib.sha256("|".join(prints).encode()).hexdigest()[:16]
    return DatasetId("+".join(s.name for s in stores), joined)


# ------------------------------------------------------------------------------------------------ modules
def sinusoidal_positions(length: int, dim: int, *, device: torch.device | None = None) -> Tensor:
    """``(length, dim)`` sine/cosine position table (Vaswani et al.; as TEMOS/TMR), any length."""
    position = torch.arange(length, dtype=torch.float32, device=device)[:, None]
    freq = torch.exp(torch.arange(0, dim, 2, dtype=torch.float32, device=device) * (-math.log(10000.0) / dim))
    table = torch.zeros(length, dim, device=device)
    table[:, 0::2] = torch.sin(position * freq)
    table[:, 1::2] = torch.cos(position * freq[: dim // 2])
    return table


class DistributionEncoder(nn.Module):
    """ACTOR-style encoder: ``[μ token, log σ² token, inputs...]`` + positions → Transformer → ``(μ, log σ²)``."""

    def __init__(
        self, in_dim: int | None, latent_dim: int, num_layers: int, num_heads: int, ff_dim: int, dropout: float
    ):
        super().__init__()
        self.projection = nn.Linear(in_dim, latent_dim) if in_dim is not None else nn.Identity()
        self.tokens = nn.Parameter(torch.randn(2, latent_dim))
        self.dropout = nn.Dropout(dropout)
        layer = nn.TransformerEncoderLayer(latent_dim, num_heads, ff_dim, dropout, activation="gelu", batch_first=True)
        self.layers = nn.TransformerEncoder(layer, num_layers, enable_nested_tensor=False)

    def forward(self, x: Tensor, mask: Tensor) -> tuple[Tensor, Tensor]:
        x = self.projection(x)
        b = x.shape[0]
        seq = torch.cat([self.tokens.expand(b, -1, -1), x], dim=1)
        seq = self.dropout(seq + sinusoidal_positions(seq.shape[1], seq.shape[2], device=seq.device))
        valid = torch.cat([mask.new_ones(b, 2), mask.bool()], dim=1)
        out = self.layers(seq, src_key_padding_mask=~valid)
        return out[:, 0], out[:, 1]


class MotionDecoder(nn.Module):
    """ACTOR-style decoder: frame-position queries attend to the latent → ``(B, F, 322)``, zero where padded."""

    def __init__(self, latent_dim: int, num_layers: int, num_heads: int, ff_dim: int, dropout: float):
        super().__init__()
        self.dropout = nn.Dropout(dropout)
        layer = nn.TransformerDecoderLayer(latent_dim, num_heads, ff_dim, dropout, activation="gelu", batch_first=True)
        self.layers = nn.TransformerDecoder(layer, num_layers)
        self.out = nn.Linear(latent_dim, FRAME_DIM)

    def forward(self, z: Tensor, frame_mask: Tensor) -> Tensor:
        b, f = frame_mask.shape
        queries = self.dropout(sinusoidal_positions(f, z.shape[-1], device=z.device).expand(b, -1, -1))
        out = self.layers(queries, z[:, None], tgt_key_padding_mask=~frame_mask.bool())
        return self.out(out) * frame_mask[..., None].to(z.dtype)


class TextMotionEvaluator(nn.Module):
    """TEMOS/TMR retrieval model on the 322 layout; see the module docstring.

    ``text_backend`` is a registry name (``"minilm"``), a backend spec dict (``{"name": "minilm", ...}``) or a
    built :class:`~motioncraft.text.backends.TextBackend` (shared with another model to load it once).
    Motions passed to :meth:`encode_motion` are in the evaluator's normalised space (what
    :class:`~motioncraft.data.datamodule.MotionDataModule` batches hold when built with the same statistics);
    :meth:`encode_raw_motion` normalises raw SMPL-X values with the evaluator's own statistics first.
    """

    mean: Tensor
    std: Tensor

    def __init__(
        self,
        text_backend: TextBackend | str | Mapping[str, Any] = "minilm",
        latent_dim: int = 256,
        ff_dim: int = 1024,
        num_layers: int = 6,
        num_heads: int = 4,
        dropout: float = 0.1,
        unit_embeddings: bool = True,
        text_cache_size: int = 1024,
    ) -> None:
        super().__init__()
        if latent_dim < 2 or latent_dim % 2 or latent_dim % num_heads:
            raise ConfigError(f"latent_dim {latent_dim} must be even and divisible by num_heads {num_heads}")
        if num_layers < 1 or not 0.0 <= dropout < 1.0:
            raise ConfigError(f"bad evaluator sizes: num_layers={num_layers}, dropout={dropout}")
        backend = _build_backend(text_backend)
        self._sizes = {
            "latent_dim": latent_dim,
            "ff_dim": ff_dim,
            "num_layers": num_layers,
            "num_heads": num_heads,
            "dropout": dropout,
            "unit_embeddings": bool(unit_embeddings),
        }
        self.latent_dim = latent_dim
        self.unit_embeddings = bool(unit_embeddings)
        # frozen backend + Linear (+ LayerNorm); its transformer layers are the distribution encoder below
        self.text_projection = TextEncoder(
            backend, width=latent_dim, num_layers=0, num_heads=num_heads, dropout=0.0, cache_size=text_cache_size
        )
        sizes = (num_layers, num_heads, ff_dim, dropout)
        self.text_encoder = DistributionEncoder(None, latent_dim, *sizes)
        self.motion_encoder = DistributionEncoder(2 * FRAME_DIM, latent_dim, *sizes)
        self.motion_decoder = MotionDecoder(latent_dim, *sizes)
        self.register_buffer("mean", torch.zeros(FRAME_DIM))
        self.register_buffer("std", torch.ones(FRAME_DIM))
        #: the dataset this evaluator was trained on (set by training and by :func:`load_evaluator`)
        self.trained_on: DatasetId | None = None

    # -- configuration ------------------------------------------------------------------------
    @property
    def text_backend(self) -> TextBackend:
        return self.text_projection.backend

    def config(self) -> dict[str, Any]:
        """Plain data that :meth:`from_config` rebuilds this module from (weights come separately)."""
        return {"text_backend": self.text_backend.spec(), **self._sizes}

    @classmethod
    def from_config(cls, config: Mapping[str, Any], *, text_backend: TextBackend | None = None) -> TextMotionEvaluator:
        config = dict(config)
        spec = dict(config.pop("text_backend"))
        if text_backend is not None and text_backend.spec() != spec:
            raise ConfigError(
                f"the given text backend {text_backend.spec()} is not the one the evaluator was trained with ({spec})"
            )
        return cls(text_backend if text_backend is not None else spec, **config)

    def set_statistics(self, mean: Tensor, std: Tensor) -> None:
        """Install the training data's per-value mean/std ``(322,)``."""
        mean = torch.as_tensor(mean, dtype=torch.float32).reshape(FRAME_DIM)
        std = torch.as_tensor(std, dtype=torch.float32).reshape(FRAME_DIM)
        if not (torch.isfinite(mean).all() and torch.isfinite(std).all() and (std > 0).all()):
            raise ValueError("normalisation statistics must be finite with a positive std")
        self.mean.copy_(mean)
        self.std.copy_(std)

    @property
    def checksum(self) -> str:
        """SHA-256 prefix of the weights and statistics (:func:`~motioncraft.checkpoints.state_fingerprint`)."""
        return state_fingerprint(self)

    def describe(self) -> str:
        """One line to print with every result: checksum, training dataset and layout."""
        data = (
            "an unrecorded dataset"
            if self.trained_on is None
            else (f"{self.trained_on.name} (manifest {self.trained_on.fingerprint})")
        )
        return f"evaluator {self.checksum}, trained on {data}, layout {layout_id()}"

    # -- encoders -----------------------------------------------------------------------------
    def normalize(self, motion: Tensor, present: Tensor | None = None) -> Tensor:
        """Raw ``(B, F, 322)`` SMPL-X values → the evaluator's normalised space (absent values → 0)."""
        z = (motion - self.mean) / self.std
        return z if present is None else z * present.to(z.dtype)[:, None, :]

    def motion_distribution(
        self, motion: Tensor, frame_mask: Tensor | None = None, present: Tensor | None = None
    ) -> tuple[Tensor, Tensor]:
        """``(μ, log σ²)`` ``(B, latent)`` of normalised motions ``(B, F, 322)``."""
        if motion.dim() != 3 or motion.shape[-1] != FRAME_DIM:
            raise ValueError(f"expected motions (B, F, {FRAME_DIM}), got {tuple(motion.shape)}")
        b, f = motion.shape[:2]
        frame_mask = _frames(frame_mask, b, f, motion.device)
        present = torch.ones(b, FRAME_DIM, dtype=torch.bool, device=motion.device) if present is None else present
        keep = present.to(motion.dtype)[:, None, :] * frame_mask[..., None].to(motion.dtype)
        x = torch.cat([motion * keep, keep.expand(b, f, FRAME_DIM)], dim=-1)
        return self.motion_encoder(x, frame_mask)

    def text_distribution(self, captions: Sequence[str]) -> tuple[Tensor, Tensor, Tensor]:
        """``(μ, log σ², sentence embedding)``; the last is the frozen backend's mean-pooled, unit-norm
        token states (all-MiniLM-L6-v2's sentence embedding), used to filter near-duplicate negatives."""
        captions = _check_captions(captions)
        states, mask = self.text_projection.frozen_features(captions)
        states, mask = states.to(self.mean.device), mask.to(self.mean.device)
        w = mask[..., None].to(states.dtype)
        sentence = nn.functional.normalize((states * w).sum(1) / w.sum(1).clamp_min(1.0), dim=-1)
        tokens = self.text_projection.project(states, mask)
        mu, logvar = self.text_encoder(tokens.tokens, tokens.mask)
        return mu, logvar, sentence

    def decode(self, z: Tensor, frame_mask: Tensor) -> Tensor:
        """Latents ``(B, latent)`` → normalised motions ``(B, F, 322)`` for the frames of ``frame_mask``."""
        return self.motion_decoder(z, frame_mask)

    def retrieval_embedding(self, mu: Tensor) -> Tensor:
        """The retrieval embedding of latent means ``μ``: unit-normalised with ``unit_embeddings``, else ``μ``."""
        return nn.functional.normalize(mu, dim=-1) if self.unit_embeddings else mu

    def encode_motion(self, motion: Tensor, frame_mask: Tensor | None = None, present: Tensor | None = None) -> Tensor:
        """Retrieval embeddings ``(B, latent)`` of NORMALISED motions."""
        return self.retrieval_embedding(self.motion_distribution(motion, frame_mask, present)[0])

    def encode_raw_motion(
        self, motion: Tensor, frame_mask: Tensor | None = None, present: Tensor | None = None
    ) -> Tensor:
        """Retrieval embeddings ``(B, latent)`` of RAW (SMPL-X valued) motions."""
        return self.encode_motion(self.normalize(motion, present), frame_mask, present)

    def encode_text(self, captions: Sequence[str]) -> Tensor:
        """Retrieval embeddings ``(B, latent)`` of captions."""
        return self.retrieval_embedding(self.text_distribution(captions)[0])


def _build_backend(backend: TextBackend | str | Mapping[str, Any]) -> TextBackend:
    if isinstance(backend, str):
        return build_text_backend(backend)
    if isinstance(backend, Mapping):
        spec = dict(backend)
        if "name" not in spec:
            raise ConfigError(f"a text backend spec needs a 'name', got {spec}")
        return build_text_backend(spec.pop("name"), **spec)
    return backend


def _frames(frame_mask: Tensor | None, b: int, f: int, device: torch.device) -> Tensor:
    if frame_mask is None:
        return torch.ones(b, f, dtype=torch.bool, device=device)
    if frame_mask.shape != (b, f):
        raise ValueError(f"frame_mask must be ({b}, {f}), got {tuple(frame_mask.shape)}")
    if not frame_mask.any(1).all():
        raise ValueError("every motion needs at least one valid frame")
    return frame_mask.bool()


def _check_captions(captions: Sequence[str]) -> list[str]:
    captions = [captions] if isinstance(captions, str) else list(captions)
    for i, c in enumerate(captions):
        if not isinstance(c, str) or not c.strip():
            raise ConfigError(f"caption {i} must be a non-empty string for retrieval, got {c!r}")
    return captions


# ------------------------------------------------------------------------------------------------ bundle
def save_evaluator(
    model: TextMotionEvaluator, out_dir: str | Path, *, overwrite: bool = False, extra: Mapping[str, Any] | None = None
) -> Path:
    """Write ``model`` as an evaluator folder (``config.json`` + ``model.safetensors``); returns the folder."""
    out_dir = Path(out_dir)
    for name in (BUNDLE_CONFIG, BUNDLE_WEIGHTS):
        if (out_dir / name).exists() and not overwrite:
            raise OutputExistsError("already holds an evaluator (pass --overwrite to replace it)", path=out_dir)
    checksum = model.checksum
    config = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "motioncraft_version": __version__,
        "model": model.config(),
        "layout": {"frame_dim": FRAME_DIM, "id": layout_id()},
        "dataset": None if model.trained_on is None else model.trained_on.to_json(),
        "checksum": checksum,
        **dict(extra or {}),
    }
    text = json.dumps(config, indent=2, sort_keys=True) + "\n"
    return write_folder(out_dir, EVALUATOR_FOLDER, model, text, {"checksum": checksum})


def read_evaluator_config(path: str | Path) -> tuple[Path, dict[str, Any]]:
    """``(folder, parsed config.json)`` of an evaluator folder (or its config file); format errors name the file."""
    return read_json_config(path, EVALUATOR_FOLDER)


def load_evaluator(
    path: str | Path,
    *,
    dataset: Any = None,
    text_backend: TextBackend | None = None,
    device: str | torch.device = "cpu",
) -> TextMotionEvaluator:
    """Rebuild a trained evaluator (eval mode) and check it fits this layout and, if given, ``dataset``.

    ``dataset`` (a :class:`DatasetId`, a :class:`~motioncraft.data.store.MotionStore`, a dataset folder or a list
    of them) is the data about to be scored; an evaluator trained on another layout or dataset raises
    :class:`ConfigError`. ``text_backend`` reuses an already built backend (it must have the recorded spec).
    Weights that do not match the recorded checksum raise :class:`InputFileError`.
    """
    folder, config = read_evaluator_config(path)
    config_path = folder / BUNDLE_CONFIG
    layout = config.get("layout") or {}
    if layout.get("frame_dim") != FRAME_DIM or layout.get("id") != layout_id():
        raise ConfigError(
            f"evaluator was trained on another motion layout ({layout.get('id')}, "
            f"frame_dim {layout.get('frame_dim')}); this MotionCraft uses {layout_id()}: retrain the evaluator for it",
            path=config_path,
        )
    trained_on = DatasetId.from_json(config["dataset"]) if config.get("dataset") else None
    if dataset is not None:
        wanted = dataset if isinstance(dataset, DatasetId) else dataset_id(dataset)
        if trained_on != wanted:
            have = "an unrecorded dataset" if trained_on is None else f"{trained_on.name!r} ({trained_on.fingerprint})"
            raise ConfigError(
                f"evaluator was trained on {have}, not on the data being scored, "
                f"{wanted.name!r} ({wanted.fingerprint}); use an evaluator trained on this dataset",
                path=config_path,
            )
    state = read_weights(folder, EVALUATOR_FOLDER)
    weights = folder / BUNDLE_WEIGHTS
    try:
        model = TextMotionEvaluator.from_config(config["model"], text_backend=text_backend)
    except (KeyError, TypeError) as exc:
        raise InputFileError(f"evaluator config is incomplete ({exc})", path=config_path) from None
    load_state_strict(model, state, source=weights)
    if config.get("checksum") != model.checksum:
        raise InputFileError(
            f"weights do not match the checksum in {BUNDLE_CONFIG} ({config.get('checksum')} vs {model.checksum}); "
            "the folder is corrupt or was edited",
            path=weights,
        )
    model.trained_on = trained_on
    return model.to(device).eval()
