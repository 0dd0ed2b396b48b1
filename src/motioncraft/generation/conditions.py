"""Turning what a user passes (`speech="talk.wav"`, `music=(samples, sr)`) into aligned condition features."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from motioncraft.errors import ConfigError

AudioInput = str | Path | tuple[np.ndarray, int]


@dataclass
class Condition:
    """One modality's features over the whole clip: ``features (T, D)`` at ``rate`` Hz."""

    modality: str
    features: torch.Tensor
    rate: float
    seconds: float
    source: dict[str, Any]

    def window(self, start_frame: int, end_frame: int, fps: float) -> tuple[torch.Tensor, torch.Tensor]:
        """Features for motion frames ``[start, end)`` and their valid mask, zero-padded past the audio's end."""
        lo = round(start_frame * self.rate / fps)
        hi = round(end_frame * self.rate / fps)
        count = max(1, hi - lo)
        out = self.features.new_zeros(count, self.features.shape[1])
        mask = torch.zeros(count, dtype=torch.bool)
        have = self.features[lo:hi]
        out[: have.shape[0]] = have
        mask[: have.shape[0]] = True
        return out, mask

    @classmethod
    def from_features(cls, modality: str, features: np.ndarray | torch.Tensor, rate: float) -> Condition:
        """Precomputed features ``(T, D)`` at ``rate`` Hz (e.g. from a built dataset)."""
        feats = torch.as_tensor(np.asarray(features, dtype=np.float32))
        if feats.dim() != 2:
            raise ConfigError(f"{modality} features must be (T, D), got {tuple(feats.shape)}")
        return cls(modality, feats, float(rate), feats.shape[0] / float(rate), {"kind": "features"})


def load_condition(modality: str, value: AudioInput | Condition, *, registry: Any = None) -> Condition:
    """Features of ``value`` (an audio path, ``(samples, sample_rate)`` or a :class:`Condition`) via the plugin."""
    from motioncraft.plugins.registry import Registry

    spec = (registry or Registry.discover()).get(modality)
    if isinstance(value, Condition):
        if value.features.shape[1] != spec.feature_dim or abs(value.rate - spec.feature_rate) > 1e-6:
            raise ConfigError(
                f"{modality} features are {value.features.shape[1]}-dim at {value.rate} Hz but the installed plugin "
                f"expects {spec.feature_dim}-dim at {spec.feature_rate} Hz"
            )
        return value
    if isinstance(value, tuple):
        if len(value) != 2:
            raise ConfigError(f"{modality}= takes a path or a (samples, sample_rate) pair")
        samples, sample_rate = value
        samples = np.asarray(samples)
        features = spec.extract(samples, sample_rate=int(sample_rate))
        seconds = (
            samples.shape[0] / float(sample_rate) if samples.ndim == 1 else max(samples.shape) / float(sample_rate)
        )
        digest = hashlib.sha256(np.ascontiguousarray(samples).tobytes()).hexdigest()
        source = {"kind": "array", "sample_rate": int(sample_rate), "sha256": digest}
    else:
        from motioncraft.audio import audio_sha256

        path = Path(value)
        features = spec.extract(path)
        seconds = features.shape[0] / spec.feature_rate
        source = {"kind": "file", "path": str(path), "sha256": audio_sha256(path)}
    features = np.asarray(features, dtype=np.float32)
    if features.ndim != 2 or features.shape[1] != spec.feature_dim:
        raise ConfigError(
            f"the {modality} plugin returned features of shape {features.shape}, expected (T, {spec.feature_dim})"
        )
    return Condition(modality, torch.from_numpy(features), float(spec.feature_rate), float(seconds), source)
