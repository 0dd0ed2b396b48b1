"""Co-speech motion driven by the synthetic speech: beat gestures, head nods, jaw, expressions, idle sway.

While a phrase is spoken the gesturing arm(s) rise into gesture space and make a beat stroke on each
stressed syllable (the stroke peaks exactly at the syllable onset, where the hand's speed drops to zero);
the head nods on the same beats; the jaw opens in proportion to the audio's energy envelope and a few
expression coefficients follow the energy; in the pauses the arms sink back and the body sways idly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from motioncraft.data.synth.audio import SpeechScript
from motioncraft.data.synth.body import Tracks
from motioncraft.data.synth.tracks import add, bumps, envelope, smooth_noise
from motioncraft.motion.layout import FPS

D = math.pi / 180.0
HANDEDNESS = ("right", "left", "both", "alternating")
#: jaw opening (radians) at the loudest moments of speech
JAW_RANGE = 0.22


@dataclass(frozen=True)
class SpeakerStyle:
    """How a speaker gestures."""

    handedness: str
    amplitude: float
    sway: float

    @classmethod
    def sample(cls, rng: np.random.Generator) -> SpeakerStyle:
        return cls(str(rng.choice(HANDEDNESS)), float(rng.uniform(0.75, 1.25)), float(rng.uniform(0.6, 1.4)))


def speaking_activity(script: SpeechScript, num_frames: int, ramp: float = 9.0) -> np.ndarray:
    """1 while a phrase is spoken, 0 in pauses ``(F,)``: it rises over ``ramp`` frames before a phrase starts
    (gestures are prepared ahead of the speech they accompany) and falls after it ends."""
    if len(script.phrases) == 0:
        return np.zeros(num_frames)
    per_phrase = [envelope(num_frames, a * FPS - 1.6 * ramp, b * FPS + ramp, ramp) for a, b in script.phrases]
    return np.max(np.stack(per_phrase), axis=0)


def gesture_tracks(
    script: SpeechScript, energy: np.ndarray, style: SpeakerStyle, rng: np.random.Generator
) -> tuple[Tracks, np.ndarray]:
    """Channel tracks of a speaker saying ``script``, and the stroke times (seconds).

    ``energy`` is the audio's RMS envelope at motion frames (see :func:`~.audio.frame_energy`).
    """
    n = len(energy)
    speaking = speaking_activity(script, n)
    level = np.percentile(energy[energy > 0], 95) if np.any(energy > 0) else 1.0
    loud = np.clip(energy / max(level, 1e-9), 0.0, 1.3)
    # beat strokes on stressed syllables, at least 0.3 s apart
    strokes: list[float] = []
    for t in script.stressed_onsets:  # over syllables (tens), not frames
        if not strokes or t - strokes[-1] >= 0.3:
            strokes.append(float(t))
    stroke_frames = np.array(strokes) * FPS
    arms = {"right": ("r",), "left": ("l",), "both": ("l", "r"), "alternating": ("l", "r")}[style.handedness]
    a = style.amplitude
    tracks: Tracks = {}
    for s in arms:
        if style.handedness == "alternating":
            mine = stroke_frames[(np.arange(len(stroke_frames)) % 2) == (0 if s == "l" else 1)]
        else:
            mine = stroke_frames
        beat = bumps(n, mine, width=2.2)
        add(
            tracks,
            n,
            **{
                f"{s}_elbow": speaking * 55 * D * a - beat * 24 * D * a,
                f"{s}_sh_flex": speaking * 22 * D * a - beat * 6 * D * a,
                f"{s}_sh_abd": speaking * 8 * D,
                f"{s}_sh_horiz": speaking * 14 * D * a,
                f"{s}_wrist": beat * 18 * D,
                f"{s}_grip": -0.18 * speaking,
                f"{s}_spread": 0.45 * beat,
            },
        )
    nod = bumps(n, stroke_frames, width=3.0)
    idle = 1.0 - 0.6 * speaking
    sway = style.sway
    add(
        tracks,
        n,
        neck_nod=6 * D * nod + 3 * D * smooth_noise(n, rng, 60.0),
        neck_shake=8 * D * smooth_noise(n, rng, 90.0),
        neck_tilt=3 * D * smooth_noise(n, rng, 120.0),
        spine_side=2.5 * D * sway * idle * smooth_noise(n, rng, 100.0),
        spine_twist=3 * D * sway * smooth_noise(n, rng, 130.0),
        root_roll=1.2 * D * sway * idle * smooth_noise(n, rng, 140.0),
        l_hip_abd=1.5 * D * sway * idle * smooth_noise(n, rng, 150.0),
        r_hip_abd=1.5 * D * sway * idle * smooth_noise(n, rng, 150.0),
        jaw=JAW_RANGE * loud,
        expr_0=1.6 * loud - 0.3,
        expr_1=0.9 * bumps(n, stroke_frames, width=4.0),
        expr_2=0.5 * smooth_noise(n, rng, 80.0),
        expr_3=0.8 * np.convolve(loud, np.ones(15) / 15.0, mode="same"),
        expr_4=0.4 * speaking,
    )
    return tracks, np.array(strokes)
