"""Speech-like and musical signals for the synthetic speech and music sequences, deterministic from a seed.

Speech (16 kHz): a script of phrases, words and syllables (4-6 syllables a second, stressed syllables
louder and pitch-accented, pauses between phrases) rendered as a harmonic voice source with a falling
pitch contour and vowel formants, plus noise bursts for consonants. Music (15,360 Hz = 30 fps x hop 512,
so the music features need no resampling): kick, snare and hi-hat patterns per genre at 80-160 BPM,
a plucked bass on the beats and a chord per bar, by simple additive synthesis. Drums are rendered by
convolving impulse trains with one-hit templates, so nothing loops over samples or events.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from scipy.signal import oaconvolve

SPEECH_SR = 16_000
MUSIC_SR = 15_360

_SPEECH_TEXT = (
    "the people we meet every day have stories worth hearing and today I want to talk about "
    "how small habits change our lives when we begin something new it often feels difficult but "
    "after a while the effort becomes natural think about learning music or cooking or speaking "
    "another language at first nothing works then slowly everything starts to make sense my "
    "grandmother used to say that patience is the most important ingredient in any recipe she "
    "was right about many things our city is growing quickly and the streets are full of energy "
    "technology connects us but sometimes it also keeps us apart let me give you an example last "
    "summer I travelled along the coast with a few friends we walked for hours watched the ocean "
    "and talked about the future nobody checked a phone that afternoon was wonderful science "
    "teaches us to ask questions and to listen carefully to the answers good teachers know this "
    "the world needs more curiosity more kindness and more honest conversation thank you all for "
    "coming tonight I hope these ideas stay with you"
)
_WORDS = tuple(_SPEECH_TEXT.split())
_HARMONICS = 20
_CONTROL = 32  # samples between updates of the harmonic gains (2 ms at 16 kHz)
# (F1, F2) formants of a few vowels, Hz
_VOWELS = np.array([(730, 1090), (270, 2290), (300, 870), (530, 1840), (570, 840), (660, 1720), (440, 1020)])


def _syllables(word: str) -> int:
    groups = 0
    prev = False
    for ch in word.lower():
        vowel = ch in "aeiouy"
        groups += vowel and not prev
        prev = vowel
    if word.endswith("e") and groups > 1 and not word.endswith(("le", "ee")):
        groups -= 1
    return max(groups, 1)


@dataclass(frozen=True)
class SpeechScript:
    """What is said and when: syllables (onset, duration, stress, vowel) grouped into phrases."""

    transcript: str
    onsets: np.ndarray  # (S,) seconds
    durations: np.ndarray  # (S,) seconds
    stress: np.ndarray  # (S,) bool
    vowels: np.ndarray  # (S,) index into the vowel table
    loudness: np.ndarray  # (S,) relative syllable amplitude
    phrases: np.ndarray  # (P, 2) start and end seconds
    duration: float
    pitch: float  # the speaker's base pitch, Hz

    @property
    def stressed_onsets(self) -> np.ndarray:
        return self.onsets[self.stress]


def speech_script(
    rng: np.random.Generator, duration: float, *, pitch: float | None = None, rate: float | None = None
) -> SpeechScript:
    """A random script filling ``duration`` seconds; ``rate`` is syllables a second (default 4-6)."""
    rate = float(rng.uniform(4.0, 6.0)) if rate is None else rate
    pitch = float(rng.uniform(95.0, 210.0)) if pitch is None else pitch
    onsets: list[float] = []
    durs: list[float] = []
    stress: list[bool] = []
    phrases: list[tuple[float, float]] = []
    words_out: list[str] = []
    t = float(rng.uniform(0.6, 1.0))  # a moment of silence first: gestures are prepared before speaking
    start_word = int(rng.integers(len(_WORDS)))
    w = start_word
    while True:  # over phrases and words (tens of them), never over samples
        n_words = int(rng.integers(3, 10))
        phrase_start = t
        phrase_words: list[str] = []
        for _ in range(n_words):
            word = _WORDS[w % len(_WORDS)]
            w += 1
            n_syl = _syllables(word)
            if t + n_syl / rate > duration - 0.3:
                break
            for s in range(n_syl):
                d = float(rng.uniform(0.8, 1.25)) / rate
                onsets.append(t)
                durs.append(d)
                stress.append(bool(s == 0 and rng.random() < (0.75 if len(word) > 3 else 0.2)))
                t += d
            t += float(rng.uniform(0.0, 0.05))
            phrase_words.append(word)
        if not phrase_words:
            break
        durs[-1] *= 1.3  # phrase-final lengthening
        phrases.append((phrase_start, onsets[-1] + durs[-1]))
        words_out.append(" ".join(phrase_words))
        t = onsets[-1] + durs[-1] + float(rng.uniform(0.3, 0.8))
        if t > duration - 0.8:
            break
    n = len(onsets)
    stress_arr = np.array(stress, dtype=bool)
    if n and not stress_arr.any():
        stress_arr[0] = True
    transcript = ", ".join(words_out)
    transcript = transcript[:1].upper() + transcript[1:]
    return SpeechScript(
        transcript=transcript,
        onsets=np.array(onsets),
        durations=np.array(durs),
        stress=stress_arr,
        vowels=rng.integers(0, len(_VOWELS), n),
        loudness=np.where(stress_arr, 1.0, 0.55) * rng.uniform(0.85, 1.1, n),
        phrases=np.array(phrases).reshape(-1, 2),
        duration=float(duration),
        pitch=pitch,
    )


def syllable_envelope(script: SpeechScript, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Amplitude envelope at times ``t`` (s), with the syllable index and the position ``u`` in it (0..1)."""
    idx = np.searchsorted(script.onsets, t, side="right") - 1
    safe = np.clip(idx, 0, max(len(script.onsets) - 1, 0))
    u = (t - script.onsets[safe]) / script.durations[safe]
    inside = (idx >= 0) & (u < 1.0)
    u = np.clip(u, 0.0, 1.0)
    shape = np.sin(np.pi * u**0.6) ** 0.8  # fast attack, slower decay
    return np.where(inside, shape * script.loudness[safe], 0.0), safe, u


def synth_speech(script: SpeechScript, rng: np.random.Generator, sample_rate: int = SPEECH_SR) -> np.ndarray:
    """Render ``script`` as mono float32 samples in [-1, 1]."""
    n = int(round(script.duration * sample_rate))
    t = np.arange(n) / sample_rate
    env, syl, u = syllable_envelope(script, t)
    # pitch: declination over each phrase, an accent on stressed syllables, slight vibrato
    ph = np.clip(np.searchsorted(script.phrases[:, 0], t, side="right") - 1, 0, None)
    span = np.maximum(script.phrases[ph, 1] - script.phrases[ph, 0], 1e-3)
    progress = np.clip((t - script.phrases[ph, 0]) / span, 0.0, 1.0)
    accent = np.where(script.stress[syl], np.sin(np.pi * u), 0.0)
    f0 = script.pitch * (1.12 - 0.25 * progress) * (1.0 + 0.14 * accent) * (1.0 + 0.01 * np.sin(2 * np.pi * 5.5 * t))
    phase = 2 * np.pi * np.cumsum(f0) / sample_rate
    # harmonic gains change slowly: evaluate them every _CONTROL samples and hold
    ctrl = slice(0, n, _CONTROL)
    formants = _VOWELS[script.vowels[syl[ctrl]]]  # (M, 2)
    sin1, cos1 = np.sin(phase), np.cos(phase)
    prev, cur = np.zeros(n), sin1  # sin(0 * phase), sin(1 * phase)
    voiced = np.zeros(n)
    for k in range(1, _HARMONICS + 1):  # over harmonics, vectorised over samples
        f = k * f0[ctrl]
        gain = (
            (
                1.0 / (1.0 + ((f - formants[:, 0]) / 110.0) ** 2)
                + 0.7 / (1.0 + ((f - formants[:, 1]) / 150.0) ** 2)
                + 0.03
            )
            / k**0.5
            * (f < 0.45 * sample_rate)
        )
        voiced += np.repeat(gain, _CONTROL)[:n] * cur
        prev, cur = cur, 2.0 * cos1 * cur - prev  # sin((k + 1) x) = 2 cos(x) sin(k x) - sin((k - 1) x)
    # consonants: short bursts of high-passed noise just before most syllable onsets
    nxt = np.clip(np.searchsorted(script.onsets, t), 0, max(len(script.onsets) - 1, 0))
    lead = script.onsets[nxt] - t
    has_burst = rng.random(len(script.onsets)) < 0.7
    burst = np.where((lead >= 0) & (lead < 0.05) & has_burst[nxt], np.exp(-lead / 0.015), 0.0)
    noise = np.diff(rng.standard_normal(n + 1))
    x = env * voiced / 6.0 + 0.12 * burst * noise + 0.002 * rng.standard_normal(n)
    return (0.9 * x / max(np.abs(x).max(), 1e-9)).astype(np.float32)


def frame_energy(samples: np.ndarray, sample_rate: int, num_frames: int, fps: float = 30.0) -> np.ndarray:
    """RMS of ``samples`` in windows of one motion frame centred on each frame time ``(F,)``."""
    x = np.asarray(samples, dtype=np.float64)
    csum = np.concatenate([[0.0], np.cumsum(x * x)])
    centers = np.arange(num_frames) / fps * sample_rate
    half = sample_rate / fps / 2.0
    lo = np.clip(np.round(centers - half).astype(np.int64), 0, len(x))
    hi = np.clip(np.round(centers + half).astype(np.int64), 0, len(x))
    return np.sqrt((csum[hi] - csum[lo]) / np.maximum(hi - lo, 1))


# ------------------------------------------------------------------------------------------------ music
@dataclass(frozen=True)
class Groove:
    """How a genre sounds: tempo range and drum patterns on the 16 sixteenth-note steps of a bar."""

    bpm: tuple[float, float]
    kick: tuple[int, ...]
    snare: tuple[int, ...]
    hat: tuple[int, ...]
    swing: float = 0.0  # delay of the off-beat sixteenths, as a fraction of a sixteenth
    bass: float = 0.5  # bass level
    pad: float = 0.25  # chord level
    major: bool = True


#: The six genres of the synthetic dance sequences and their music.
GROOVES: Mapping[str, Groove] = MappingProxyType(
    {
        "street": Groove(
            (84, 100), kick=(0, 7, 10), snare=(4, 12), hat=tuple(range(0, 16, 2)), swing=0.3, bass=0.7, major=False
        ),
        "house": Groove((118, 128), kick=(0, 4, 8, 12), snare=(4, 12), hat=(2, 6, 10, 14), bass=0.5, pad=0.3),
        "latin": Groove((96, 112), kick=(0, 4, 8, 12), snare=(3, 6, 11, 14), hat=tuple(range(0, 16, 2)), bass=0.6),
        "pop": Groove((104, 122), kick=(0, 6, 8), snare=(4, 12), hat=tuple(range(0, 16, 2)), pad=0.35),
        "folk": Groove((80, 96), kick=(0, 8), snare=(12,), hat=(4, 12), bass=0.4, pad=0.45, major=False),
        "electro": Groove(
            (136, 160), kick=(0, 10), snare=(4, 12), hat=tuple(range(16)), bass=0.6, pad=0.2, major=False
        ),
    }
)
GENRES: tuple[str, ...] = tuple(GROOVES)
_MAJOR = ((0, 4, 7), (5, 9, 12), (7, 11, 14), (9, 12, 16))  # I IV V vi
_MINOR = ((0, 3, 7), (8, 12, 15), (3, 7, 10), (10, 14, 17))  # i VI III VII


@dataclass(frozen=True)
class Score:
    """A piece of music: genre, tempo, beat times (the first of every four is a downbeat) and harmony."""

    genre: str
    bpm: float
    offset: float  # seconds before the first beat
    duration: float
    root: int  # MIDI note of the key
    progression: tuple[int, ...]  # chord index per bar, cycled

    @property
    def beat_period(self) -> float:
        return 60.0 / self.bpm

    @property
    def beats(self) -> np.ndarray:
        """Times of all beats inside the piece, seconds."""
        n = int(math.floor((self.duration - self.offset) / self.beat_period)) + 1
        times = self.offset + self.beat_period * np.arange(n)
        return times[times < self.duration]


def music_score(genre: str, rng: np.random.Generator, duration: float) -> Score:
    """A random piece of ``genre`` lasting ``duration`` seconds."""
    groove = GROOVES[genre]
    progression = tuple(int(i) for i in rng.permutation(4))
    return Score(
        genre=genre,
        bpm=float(rng.uniform(*groove.bpm)),
        offset=float(rng.uniform(0.15, 0.45)),
        duration=float(duration),
        root=int(rng.integers(40, 48)),
        progression=progression,
    )


def _midi_hz(note: np.ndarray | float) -> np.ndarray:
    return 440.0 * 2.0 ** ((np.asarray(note, dtype=np.float64) - 69.0) / 12.0)


def _hit_train(
    score: Score,
    steps: tuple[int, ...],
    swing: float,
    sample_rate: int,
    n: int,
    rng: np.random.Generator,
    accent: float = 0.25,
) -> np.ndarray:
    """Impulses (with slight velocity variation) at the given sixteenth steps of every bar."""
    sixteenth = score.beat_period / 4.0
    bars = int(math.ceil((score.duration - score.offset) / (4 * score.beat_period))) + 1
    grid = np.arange(bars)[:, None] * 16 + np.array(steps)[None, :]
    times = score.offset + grid * sixteenth + (np.array(steps) % 2)[None, :] * swing * sixteenth
    times = times.ravel()
    times = times[(times >= 0) & (times < score.duration)]
    velocity = 1.0 - accent * rng.random(len(times))
    train = np.zeros(n)
    np.add.at(train, np.minimum((times * sample_rate).astype(np.int64), n - 1), velocity)
    return train


def synth_music(score: Score, rng: np.random.Generator, sample_rate: int = MUSIC_SR) -> np.ndarray:
    """Render ``score`` as mono float32 samples in [-1, 1]."""
    groove = GROOVES[score.genre]
    n = int(round(score.duration * sample_rate))
    t = np.arange(n) / sample_rate
    # one-hit templates
    tk = np.arange(int(0.35 * sample_rate)) / sample_rate
    kick = np.sin(2 * np.pi * (45.0 * tk + 65.0 * 0.04 * (1.0 - np.exp(-tk / 0.04)))) * np.exp(-tk / 0.12)
    ts = np.arange(int(0.2 * sample_rate)) / sample_rate
    snare = (0.6 * np.diff(rng.standard_normal(len(ts) + 1)) + 0.5 * np.sin(2 * np.pi * 185.0 * ts)) * np.exp(
        -ts / 0.06
    )
    th = np.arange(int(0.06 * sample_rate)) / sample_rate
    hat = np.diff(np.diff(rng.standard_normal(len(th) + 2))) * np.exp(-th / 0.012)
    drums = (
        oaconvolve(_hit_train(score, groove.kick, 0.0, sample_rate, n, rng, 0.1), kick)[:n]
        + 0.55 * oaconvolve(_hit_train(score, groove.snare, groove.swing, sample_rate, n, rng), snare)[:n]
        + 0.12 * oaconvolve(_hit_train(score, groove.hat, groove.swing, sample_rate, n, rng, 0.5), hat)[:n]
    )
    # harmony: the bar's chord as a pad, its root plucked on every beat as the bass
    chords = _MAJOR if groove.major else _MINOR
    since = t - score.offset
    bar = np.clip(np.floor(since / (4 * score.beat_period)).astype(np.int64), 0, None)
    chord = np.array(chords)[np.array(score.progression)[bar % len(score.progression)]]  # (N, 3)
    in_bar = np.mod(since, 4 * score.beat_period) / (4 * score.beat_period)
    pad_env = np.where(since >= 0, np.sin(np.pi * in_bar) ** 0.5, 0.0)
    pad = (np.sin(2 * np.pi * _midi_hz(score.root + 24 + chord) * t[:, None]).sum(axis=1)) * pad_env / 3.0
    tau = np.mod(since, score.beat_period)
    pluck = np.where(since >= 0, (1.0 - np.exp(-tau / 0.004)) * np.exp(-tau / 0.22), 0.0)
    bass = np.sin(2 * np.pi * _midi_hz(score.root + chord[:, 0]) * tau) * pluck
    x = drums + groove.pad * pad + groove.bass * bass
    return (0.9 * x / max(np.abs(x).max(), 1e-9)).astype(np.float32)
