"""The speech modality's :class:`~motioncraft.plugins.spec.ModalitySpec` (plain data, no torch)."""

from __future__ import annotations

from motioncraft.plugins.spec import BranchDefaults, ModalitySpec
from motioncraft_speech import __version__

#: the plugin API version this package was written against (the core reads 1 and 2)
API_VERSION = 2
#: prosody channels per feature frame (see ``motioncraft_speech.features``)
FEATURE_DIM = 2
#: feature frames per second
FEATURE_RATE = 30.0
#: the paper's S2G window and stride, in motion frames (30 fps): consecutive, non-overlapping ~2.1 s clips
WINDOW = 64
STRIDE = 64

SPEC = ModalitySpec(
    name="speech",
    api_version=API_VERSION,
    version=__version__,
    description="co-speech gesture from raw speech audio (2-dim prosody features, BEAT2 / S2G)",
    feature_dim=FEATURE_DIM,
    feature_rate=FEATURE_RATE,
    extractor_ref="motioncraft_speech.features:extract_features",
    encoder_ref="motioncraft_speech.encoder:SpeechEncoder",
    dataset_ref="motioncraft_speech.dataset:SpeechWindows",
    recipes="motioncraft_speech:recipes",
    window=WINDOW,
    stride=STRIDE,
    # the MC-Bench S2G columns, in the paper's order
    metrics=("fid_h", "fid_b", "face_l2", "beat_align", "diversity"),
    beats_ref="motioncraft_speech.beats:feature_beats",
    streamer_ref="motioncraft_speech.streaming:SpeechFeatureStream",
    task="s2g",
    title="Speech-to-Gesture",
    input_suffixes=(".wav", ".flac", ".ogg", ".mp3"),
    # the paper's Local-Unfreeze for speech-to-gesture: the hands' and the face's encoders/decoders
    # guidance 1.5, not the core's 2.5: on the synthetic set's speech branch 2.5 doubled the motion's diversity
    # (29.7 against the real 15.2) and its root motion; 1.5 scored better on every S2G column
    # (benchmarks/RESULTS.md, "The speech guidance weight")
    branch=BranchDefaults(num_blocks=2, local_parts=("left_hand", "right_hand", "face"), guidance=1.5),
)
