"""Channel timelines: eased keyframes, oscillations, concatenation and conversion to MC-Bench frames.

Time is measured in motion frames (30 fps). Keyframed channels move between keys with a smoothstep, so
their velocity is zero at every key: a key is where a movement starts or stops (used to put dance hits on
musical beats) and consecutive actions join without jumps.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from types import MappingProxyType

import numpy as np

from motioncraft.data.synth.body import BODY_CHANNELS, RestSkeleton, Tracks, body_values_batch
from motioncraft.data.synth.hands_face import FACE_HAND_CHANNELS, face_hand_values
from motioncraft.motion.layout import FRAME_DIM, SLICES

#: Every channel a generator may write, with its rest value.
CHANNELS: Mapping[str, float] = MappingProxyType(dict(BODY_CHANNELS) | dict(FACE_HAND_CHANNELS))
#: Channels that accumulate (heading and distance travelled): a following action continues from their last value.
RELATIVE_CHANNELS = ("yaw", "fwd", "side")


def ease(u: np.ndarray) -> np.ndarray:
    """Smoothstep on ``[0, 1]`` (clipped): zero slope at both ends."""
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def keyed(num_frames: int, times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Sample eased piecewise motion through keys ``(times[k], values[k])`` at frames ``0..num_frames-1``.

    Before the first and after the last key the value is held. ``times`` must be non-decreasing.
    """
    times = np.asarray(times, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    t = np.arange(num_frames, dtype=np.float64)
    if len(times) == 1:
        return np.full(num_frames, values[0])
    k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    span = np.maximum(times[k + 1] - times[k], 1e-9)
    w = ease((t - times[k]) / span)
    return values[k] + (values[k + 1] - values[k]) * w


class Keys:
    """A keyframe timeline of channel values; unmentioned channels hold their last value.

    ``Keys(start).to(12, l_knee=1.2).hold(5).to(12, l_knee=0.05)`` bends and straightens the left knee.
    """

    def __init__(self, start: Mapping[str, float] | None = None):
        self.time = 0.0
        self._start = dict(start or {})
        self._last: dict[str, float] = {}
        self._keys: dict[str, list[tuple[float, float]]] = {}
        unknown = set(self._start) - set(CHANNELS)
        if unknown:
            raise KeyError(f"unknown channels {sorted(unknown)}")

    def value(self, channel: str) -> float:
        """The channel's current (last keyed) value."""
        if channel in self._last:
            return self._last[channel]
        return self._start.get(channel, CHANNELS[channel])

    def to(self, frames: float, /, **values: float) -> Keys:
        """Move the given channels to ``values`` over ``frames`` frames (eased), holding the others."""
        if frames < 0:
            raise ValueError("frames must be >= 0")
        end = self.time + frames
        for name, v in values.items():
            if name not in CHANNELS:
                raise KeyError(f"unknown channel {name!r}")
            keys = self._keys.setdefault(name, [(0.0, self.value(name))])
            if keys[-1][0] < self.time:
                keys.append((self.time, keys[-1][1]))  # hold until this move starts
            keys.append((end, float(v)))
            self._last[name] = float(v)
        self.time = end
        return self

    def hold(self, frames: float) -> Keys:
        """Keep every channel still for ``frames`` frames."""
        return self.to(frames)

    def pose(self, frames: float, pose: Mapping[str, float]) -> Keys:
        """:meth:`to` with a mapping (for poses kept as dictionaries)."""
        return self.to(frames, **pose)

    @property
    def num_frames(self) -> int:
        return int(np.ceil(self.time)) + 1

    def render(self, num_frames: int | None = None) -> Tracks:
        """Tracks ``(F,)`` for every keyed or started channel (``F`` defaults to cover all keys)."""
        n = self.num_frames if num_frames is None else num_frames
        out: Tracks = {name: np.full(n, v) for name, v in self._start.items()}
        for name, keys in self._keys.items():
            arr = np.asarray(keys)
            out[name] = keyed(n, arr[:, 0], arr[:, 1])
        return out


def envelope(num_frames: int, start: float, stop: float, ramp: float) -> np.ndarray:
    """0 outside ``[start, stop]``, 1 inside, with eased ramps of ``ramp`` frames inside the interval."""
    t = np.arange(num_frames, dtype=np.float64)
    ramp = max(ramp, 1e-6)
    return ease((t - start) / ramp) * ease((stop - t) / ramp)


def phase(num_frames: int, start: float, period: float) -> np.ndarray:
    """Cycle phase ``2*pi*(t - start)/period`` at every frame."""
    return 2.0 * np.pi * (np.arange(num_frames, dtype=np.float64) - start) / period


def bumps(num_frames: int, centers: np.ndarray, width: float, heights: np.ndarray | float = 1.0) -> np.ndarray:
    """A sum of Gaussian bumps (std ``width`` frames) centred at ``centers`` (frames); zero slope at each peak."""
    t = np.arange(num_frames, dtype=np.float64)[:, None]
    centers = np.asarray(centers, dtype=np.float64)[None, :]
    h = np.broadcast_to(np.asarray(heights, dtype=np.float64), centers.shape[1:])
    return (np.exp(-0.5 * ((t - centers) / width) ** 2) * h).sum(axis=1)


def smooth_noise(num_frames: int, rng: np.random.Generator, period: float, components: int = 3) -> np.ndarray:
    """Smooth zero-mean wander with unit-ish amplitude: a few sinusoids with periods around ``period`` frames."""
    t = np.arange(num_frames, dtype=np.float64)[:, None]
    periods = period * rng.uniform(0.6, 1.6, components)
    phases = rng.uniform(0.0, 2 * np.pi, components)
    amps = rng.uniform(0.5, 1.0, components)
    return (np.sin(2 * np.pi * t / periods + phases) * amps).sum(axis=1) / np.sqrt(components * 0.4)


def add(tracks: Tracks, num_frames: int, **offsets: np.ndarray | float) -> Tracks:
    """Add per-frame offsets to channels (missing channels start from their rest value); returns ``tracks``."""
    for name, off in offsets.items():
        base = tracks.get(name)
        if base is None:
            base = np.full(num_frames, CHANNELS[name])
        tracks[name] = base + off
    return tracks


def concat(first: Tracks, n_first: int, second: Tracks, n_second: int, overlap: int = 8) -> tuple[Tracks, int]:
    """Join two performances, cross-fading ``overlap`` frames; relative channels continue where ``first`` ends."""
    overlap = max(0, min(overlap, n_first - 1, n_second - 1))
    n = n_first + n_second - overlap
    w = ease((np.arange(overlap, dtype=np.float64) + 1.0) / (overlap + 1.0))
    out: Tracks = {}
    for name in sorted(set(first) | set(second)):
        a = first.get(name, np.full(n_first, CHANNELS[name]))
        b = second.get(name, np.full(n_second, CHANNELS[name]))
        if name in RELATIVE_CHANNELS:
            b = b - b[0] + a[-1]
        joined = np.empty(n)
        joined[: n_first - overlap] = a[: n_first - overlap]
        joined[n_first - overlap : n_first] = a[n_first - overlap :] * (1.0 - w) + b[:overlap] * w
        joined[n_first:] = b[overlap:]
        out[name] = joined
    return out, n


def to_frames(tracks: Mapping[str, np.ndarray], num_frames: int, skeleton: RestSkeleton) -> np.ndarray:
    """The ``(F, 322)`` float32 MC-Bench frames of a performance on body shape ``skeleton``."""
    return to_frames_batch([(tracks, num_frames, skeleton)])[0]


def to_frames_batch(items: Sequence[tuple[Mapping[str, np.ndarray], int, RestSkeleton]]) -> list[np.ndarray]:
    """:func:`to_frames` for many performances, converted together (much faster than one at a time)."""
    bodies = body_values_batch([({k: v for k, v in t.items() if k in BODY_CHANNELS}, n, sk) for t, n, sk in items])
    for (tracks, n, _), frames in zip(items, bodies, strict=True):
        face_hand_values(tracks, n, frames)
    return [f.astype(np.float32) for f in bodies]


def present_mask() -> np.ndarray:
    """What a synthetic sequence drives: everything but the face shape (which stays neutral 0)."""
    mask = np.ones(FRAME_DIM, dtype=np.bool_)
    mask[SLICES["face_shape"]] = False
    return mask
