"""The music condition: 35 values per 30 fps motion frame (the FineDance / EDGE convention).

Columns: onset envelope 1 | MFCC 20 | chroma CENS 12 | onset-peak one-hot 1 | beat one-hot 1.

We analyse at 15,360 Hz with a hop of 512 samples, i.e. exactly one frame per 30 fps motion frame
(EDGE's convention). The paper's "76,800 Hz, hop 512" is the same analysis at 150 fps, five frames per
motion frame, which a 30 fps model would have to pool again; we use 15,360 Hz. Frame ``t`` is centred at
``t / 30`` s, and a clip of ``d`` seconds has ``T = round(30 d)`` frames.

Differences from EDGE's script, all so that a long file can be processed in chunks with the same result
as in one piece (up to float32 rounding), and identically on librosa 0.11 and 1.0:

- the log-mel spectrogram (2048-point FFT, 128 bands) uses a fixed reference (0 dB = full scale,
  floor -100 dB) instead of the per-file maximum with an 80 dB range; MFCCs are its DCT as in
  ``librosa.feature.mfcc``;
- the onset envelope is the spectral flux of that spectrogram (mean positive rise per band), delayed
  by one frame: a log spectrum already rises when a sound enters the leading edge of the 2048-sample
  window, one frame early (librosa delays by two, one frame late). A tone starting on frame ``t``
  peaks on frame ``t``. The first frames, whose previous window reaches before the signal, are 0;
- chroma CENS assumes A440 tuning (librosa would estimate the tuning per call, i.e. per chunk);
- the tempo is ``librosa.feature.tempo`` on the mean tempogram of 5-minute envelope pieces (one piece
  below 5 minutes, which is exactly librosa's estimate), and the beats come from
  ``librosa.beat.beat_track`` on the envelope with that tempo and tightness 100 (as EDGE).

Memory does not grow with the file's length beyond the (T, 35) result: audio is streamed in 60 s
chunks with a 2.1 s overlap (``motioncraft.audio.iter_frame_chunks``). A 3-minute file takes about
2.6 s on one CPU core, mostly the constant-Q transform behind the chroma.
"""

from __future__ import annotations

from dataclasses import dataclass

import librosa
import numpy as np

from motioncraft.audio.analysis import analyze_in_chunks
from motioncraft.audio.load import DEFAULT_MAX_SECONDS, AudioSource

#: values per feature frame
FEATURE_DIM = 35
#: feature frames per second (one per motion frame)
FEATURE_RATE = 30.0
#: analysis sample rate: ``HOP_LENGTH * FEATURE_RATE``
SAMPLE_RATE = 15360
HOP_LENGTH = 512
N_FFT = 2048
N_MELS = 128
N_MFCC = 20
#: column layout
ENVELOPE = slice(0, 1)
MFCC = slice(1, 21)
CHROMA = slice(21, 33)
ONSET_PEAK = 33
BEAT = 34

_TIGHTNESS = 100.0
# The chroma CQT's longest filter (C1, 36 bins/octave) spans ~1.6 s and CENS smooths over 41 frames:
# 64 frames (2.13 s) of context on each side of a chunk make chunked and whole-file results agree.
_CONTEXT_FRAMES = 64
_CHUNK_FRAMES = 1800  # 60 s
_TEMPO_PIECE_FRAMES = 9000  # 5 min
_ONSET_DELAY = N_FFT // (2 * HOP_LENGTH) - 1  # frames; see the module docstring
_START_FRAMES = N_FFT // (2 * HOP_LENGTH) + 1 + _ONSET_DELAY  # envelope frames that compare against padding


@dataclass(frozen=True)
class MusicAnalysis:
    """Features and the rhythm estimates behind their beat column."""

    #: ``(T, 35)`` float32, columns as in the module docstring
    features: np.ndarray
    #: the global tempo used for beat tracking, beats per minute
    tempo_bpm: float
    #: frame indices of the tracked beats (``features[beat_frames, BEAT] == 1``)
    beat_frames: np.ndarray
    #: frame indices of the detected onset peaks
    onset_frames: np.ndarray

    @property
    def beat_times(self) -> np.ndarray:
        """Beat times in seconds."""
        return self.beat_frames / FEATURE_RATE


def analyze(
    source: AudioSource, sample_rate: int | None = None, *, max_seconds: float | None = DEFAULT_MAX_SECONDS
) -> MusicAnalysis:
    """Features plus tempo, beats and onsets of an audio file or array.

    ``source`` and ``sample_rate`` are as in :func:`motioncraft.audio.load_audio`; any bad input raises
    :class:`~motioncraft.errors.InputFileError`.
    """
    envelope, mfcc, chroma = analyze_in_chunks(
        source,
        sample_rate,
        _frame_features,
        target_sr=SAMPLE_RATE,
        hop_length=HOP_LENGTH,
        context_frames=_CONTEXT_FRAMES,
        chunk_frames=_CHUNK_FRAMES,
        max_seconds=max_seconds,
    )
    envelope = envelope[0]
    envelope[:_START_FRAMES] = 0.0
    onsets = librosa.onset.onset_detect(onset_envelope=envelope, sr=SAMPLE_RATE, hop_length=HOP_LENGTH)
    tempo = _tempo(envelope)
    _, beats = librosa.beat.beat_track(
        onset_envelope=envelope, sr=SAMPLE_RATE, hop_length=HOP_LENGTH, bpm=tempo, tightness=_TIGHTNESS
    )
    features = np.zeros((envelope.shape[0], FEATURE_DIM), dtype=np.float32)
    features[:, ENVELOPE], features[:, MFCC], features[:, CHROMA] = envelope[:, None], mfcc.T, chroma.T
    features[onsets, ONSET_PEAK] = 1.0
    features[beats, BEAT] = 1.0
    return MusicAnalysis(features, tempo, np.asarray(beats, dtype=np.int64), np.asarray(onsets, dtype=np.int64))


def extract_features(
    source: AudioSource, sample_rate: int | None = None, *, max_seconds: float | None = DEFAULT_MAX_SECONDS
) -> np.ndarray:
    """Music features ``(T, 35)`` float32 at 30 fps (see the module docstring and :func:`analyze`)."""
    return analyze(source, sample_rate, max_seconds=max_seconds).features


def beat_times(source: AudioSource, sample_rate: int | None = None) -> np.ndarray:
    """Beat times in seconds, from a ``(T, 35)`` feature array or from audio (a path or samples).

    A 2-D float array with 35 columns is taken as features; anything else is audio for :func:`analyze`.
    """
    if isinstance(source, np.ndarray) and source.ndim == 2 and source.shape[1] == FEATURE_DIM:
        return np.flatnonzero(source[:, BEAT] > 0.5) / FEATURE_RATE
    return analyze(source, sample_rate).beat_times


def _frame_features(samples: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Onset envelope ``(1, frames)``, MFCC ``(20, frames)`` and chroma CENS ``(12, frames)`` of every centred
    frame of ``samples``."""
    mel = librosa.feature.melspectrogram(
        y=samples, sr=SAMPLE_RATE, n_fft=N_FFT, hop_length=HOP_LENGTH, n_mels=N_MELS, center=True
    )
    log_mel = librosa.power_to_db(mel, ref=1.0, amin=1e-10, top_db=None)  # fixed reference: chunk-independent
    flux = np.maximum(np.diff(log_mel, axis=1), 0.0).mean(axis=0)  # flux[t - 1]: the rise into frame t
    envelope = np.zeros((1, log_mel.shape[1]))
    envelope[0, 1 + _ONSET_DELAY :] = flux[: len(flux) - _ONSET_DELAY]
    mfcc = librosa.feature.mfcc(S=log_mel, n_mfcc=N_MFCC)
    chroma = librosa.feature.chroma_cens(y=samples, sr=SAMPLE_RATE, hop_length=HOP_LENGTH, tuning=0.0)
    frames = min(log_mel.shape[1], chroma.shape[1])
    return envelope[:, :frames], mfcc[:, :frames], chroma[:, :frames]


def _tempo(envelope: np.ndarray) -> float:
    """Global tempo (BPM) from the mean autocorrelation tempogram of bounded-size envelope pieces."""
    pieces = np.array_split(envelope, max(1, round(len(envelope) / _TEMPO_PIECE_FRAMES)))
    weights = np.array([len(p) for p in pieces], dtype=np.float64)
    # librosa.feature.tempo's own window (ac_size = 8 s), so one piece reproduces its estimate exactly
    win_length = int(librosa.time_to_frames(8.0, sr=SAMPLE_RATE, hop_length=HOP_LENGTH))
    grams = [
        librosa.feature.tempogram(onset_envelope=p, sr=SAMPLE_RATE, hop_length=HOP_LENGTH, win_length=win_length).mean(
            axis=1
        )
        for p in pieces
    ]
    mean_gram = np.average(np.stack(grams), axis=0, weights=weights)[:, None]
    return float(librosa.feature.tempo(tg=mean_gram, sr=SAMPLE_RATE, hop_length=HOP_LENGTH)[0])
