"""The music modality's :class:`~motioncraft.plugins.spec.ModalitySpec` (plain data, no torch)."""

from __future__ import annotations

from motioncraft.plugins.spec import BranchDefaults, ModalitySpec
from motioncraft_music import __version__

#: the plugin API version this package was written against (the core reads 1 and 2)
API_VERSION = 2
#: onset envelope 1 + MFCC 20 + chroma_cens 12 + onset peak 1 + beat 1 (docs/design.md §6)
FEATURE_DIM = 35
#: feature frames per second (hop 512 at 15,360 Hz)
FEATURE_RATE = 30.0
#: the paper's M2D window and stride, in motion frames (30 fps): 4 s clips overlapping by 3 s (FineDance's)
WINDOW = 120
STRIDE = 30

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
    window=WINDOW,
    stride=STRIDE,
    # the MC-Bench M2D columns, in the paper's order
    metrics=("fid_h", "fid_b", "diversity", "beat_align"),
    beats_ref="motioncraft_music.beats:feature_beats",
    task="m2d",
    title="Music-to-Dance",
    input_suffixes=(".wav", ".flac", ".ogg", ".mp3"),
    # the paper's Local-Unfreeze for music-to-dance: the hands' encoders/decoders
    branch=BranchDefaults(num_blocks=3, local_parts=("left_hand", "right_hand")),
)
