"""The speech condition: 2 prosody channels per 30 fps motion frame.

The paper uses "2-dim prosody features" extracted with librosa; the authors' code used, per audio
sample at 16 kHz, the rolling max |amplitude| over 1024 samples and an onset one-hot, then strided
convolutions down to the motion rate. We compute the same two cues directly at the motion rate, as
smooth and gain-invariant values rather than a raw amplitude and a thresholded one-hot:

0. **energy**: log RMS over a 1024-sample (67 ms) window, in units of 20 dB relative to the file's
   loud-speech level (its 95th percentile), floored at -80 dB, i.e. in [-4, ~0.5]. Relative, so the
   microphone gain and recording level do not matter.
1. **onset**: spectral flux of the 64-band log-mel spectrogram (mean positive rise in dB per band
   between consecutive frames) divided by 10: 0 in steady sound, ~1-4 at syllable and word onsets.
   A difference of logarithms, so gain-invariant too. It is kept continuous because a peak-picked
   one-hot depends on thresholds and discards the onset's strength. A tone starting on frame ``t``
   peaks on frame ``t``; the first two frames, whose previous window reaches before the signal, are 0.

Pitch was rejected: librosa's pyin needs ~0.14 s per second of audio on one CPU core (25 s for a
3-minute file, ~40x this extractor) and its voicing decisions are unreliable on breathy or noisy
speech; energy and onsets carry the rhythm that beat gestures follow.

Audio is resampled to 15,360 Hz so that a hop of 512 samples is exactly one 30 fps motion frame;
frame ``t`` is centred at ``t / 30`` s and a clip of ``d`` seconds has ``T = round(30 d)`` frames.
Extraction streams the file in 60 s chunks with overlap (``motioncraft.audio.iter_frame_chunks``),
so memory does not grow with the length; the result equals processing the whole signal at once up
to float32 rounding (BLAS kernels sum in a matrix-size-dependent order) and is deterministic. A 3-minute file takes about 0.6 s on one CPU core.
"""

from __future__ import annotations

import librosa
import numpy as np

from motioncraft.audio.analysis import analyze_in_chunks
from motioncraft.audio.load import DEFAULT_MAX_SECONDS, AudioSource

#: channels per feature frame: ``[energy, onset]``
FEATURE_DIM = 2
#: feature frames per second (one per motion frame)
FEATURE_RATE = 30.0
#: analysis sample rate: ``HOP_LENGTH * FEATURE_RATE``
SAMPLE_RATE = 15360
HOP_LENGTH = 512
N_FFT = 1024
N_MELS = 64
#: column indices
ENERGY, ONSET = 0, 1

_FLOOR_DB = -80.0  # energy floor relative to the loud-speech level
_ABS_FLOOR = 1e-5  # RMS floor (-100 dBFS) before taking the log
_LOUD_PERCENTILE = 95.0
_ENERGY_UNIT_DB = 20.0
_ONSET_UNIT_DB = 10.0
_CONTEXT_FRAMES = 4  # > half a window (1 frame) + the one previous frame the flux needs
_CHUNK_FRAMES = 1800  # 60 s
_START_FRAMES = N_FFT // (2 * HOP_LENGTH) + 1  # onset frames that compare against the padding before t = 0


def extract_features(
    source: AudioSource, sample_rate: int | None = None, *, max_seconds: float | None = DEFAULT_MAX_SECONDS
) -> np.ndarray:
    """Prosody features ``(T, 2)`` float32 at 30 fps from an audio file or array (see the module docstring).

    ``source`` and ``sample_rate`` are as in :func:`motioncraft.audio.load_audio`; any bad input raises
    :class:`~motioncraft.errors.InputFileError`.
    """
    e, o = analyze_in_chunks(
        source,
        sample_rate,
        _frame_features,
        target_sr=SAMPLE_RATE,
        hop_length=HOP_LENGTH,
        context_frames=_CONTEXT_FRAMES,
        chunk_frames=_CHUNK_FRAMES,
        max_seconds=max_seconds,
    )
    o[:_START_FRAMES] = 0.0
    loud = np.percentile(e, _LOUD_PERCENTILE)
    relative = np.maximum(e - loud, _FLOOR_DB) / _ENERGY_UNIT_DB
    return np.stack([relative, o / _ONSET_UNIT_DB], axis=1).astype(np.float32)


def _frame_features(samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Absolute energy (dBFS) and spectral flux (dB) of every centred frame of ``samples``."""
    rms = librosa.feature.rms(y=samples, frame_length=N_FFT, hop_length=HOP_LENGTH, center=True)[0]
    energy_db = 20.0 * np.log10(np.maximum(rms, _ABS_FLOOR))
    mel = librosa.feature.melspectrogram(
        y=samples, sr=SAMPLE_RATE, n_fft=N_FFT, hop_length=HOP_LENGTH, n_mels=N_MELS, center=True
    )
    log_mel = librosa.power_to_db(mel, ref=1.0, amin=1e-10, top_db=None)  # fixed reference: chunk-independent
    flux = np.zeros(log_mel.shape[1], dtype=np.float64)
    flux[1:] = np.maximum(np.diff(log_mel, axis=1), 0.0).mean(axis=0)
    return energy_db, flux
