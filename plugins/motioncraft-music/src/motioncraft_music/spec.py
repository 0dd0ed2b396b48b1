"""The music modality's :class:`~motioncraft.plugins.spec.ModalitySpec` (plain data, no torch)."""

from __future__ import annotations

from motioncraft.plugins.spec import BranchDefaults, ModalitySpec
from motioncraft_music import __version__

#: the plugin API version this package was written against (the core refuses other versions)
API_VERSION = 1
#: onset envelope 1 + MFCC 20 + chroma_cens 12 + onset peak 1 + beat 1 (DESIGN.md §6)
FEATURE_DIM = 35
#: feature frames per second (hop 512 at 15,360 Hz)
FEATURE_RATE = 30.0

SPEC = ModalitySpec(
    name="music",
    api_version=API_VERSION,
    version=__version__,
    description="music-to-dance from raw music audio (35-dim rhythm/timbre features, FineDance / M2D)",
    feature_dim=FEATURE_DIM,
    feature_rate=FEATURE_RATE,
    extractor_ref="motioncraft_music.features:extract_features",
    encoder_ref="motioncraft_music.encoder:MusicEncoder",
    dataset_ref="motioncraft_music.dataset:MusicWindows",
    recipes="motioncraft_music:recipes",
    input_suffixes=(".wav", ".flac", ".ogg", ".mp3"),
    # the paper's Local-Unfreeze for music-to-dance: the hands' encoders/decoders
    branch=BranchDefaults(num_blocks=3, local_parts=("left_hand", "right_hand")),
)
