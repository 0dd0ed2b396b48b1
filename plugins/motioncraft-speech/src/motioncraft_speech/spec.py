"""The speech modality's :class:`~motioncraft.plugins.spec.ModalitySpec` (plain data, no torch)."""

from __future__ import annotations

from motioncraft.plugins.spec import BranchDefaults, ModalitySpec
from motioncraft_speech import __version__

#: the plugin API version this package was written against (the core refuses other versions)
API_VERSION = 1
#: prosody channels per feature frame (see ``motioncraft_speech.features``)
FEATURE_DIM = 2
#: feature frames per second
FEATURE_RATE = 30.0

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
    input_suffixes=(".wav", ".flac", ".ogg", ".mp3"),
    # the paper's Local-Unfreeze for speech-to-gesture: the hands' and the face's encoders/decoders
    branch=BranchDefaults(num_blocks=2, local_parts=("left_hand", "right_hand", "face")),
)
