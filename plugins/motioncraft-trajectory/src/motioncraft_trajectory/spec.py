"""The ModalitySpec of the trajectory modality (plain data, no torch)."""

from __future__ import annotations

from motioncraft.plugins.spec import BranchDefaults, ModalitySpec

from motioncraft_trajectory import __version__

#: the plugin API version this package was written against
API_VERSION = 2
#: the modality's name: entry point, recipes, dataset feature track and branch all use it
NAME = "trajectory"
#: channels per feature frame
FEATURE_DIM = 4
#: feature frames per second
FEATURE_RATE = 30.0
#: default training and evaluation window and stride, in motion frames (30 fps)
WINDOW = 64
STRIDE = 64

SPEC = ModalitySpec(
    name=NAME,
    api_version=API_VERSION,
    version=__version__,
    description="root-path control: the body follows a ground-plane path (x, z, heading) given as a CSV",
    feature_dim=FEATURE_DIM,
    feature_rate=FEATURE_RATE,
    extractor_ref="motioncraft_trajectory.features:extract_features",
    encoder_ref="motioncraft_trajectory.encoder:TrajectoryEncoder",
    dataset_ref="motioncraft_trajectory.dataset:TrajectoryWindows",
    recipes="motioncraft_trajectory:recipes",
    window=WINDOW,
    stride=STRIDE,
    # the generic MC-Bench metrics 'motioncraft eval' scores for this modality, in table order
    metrics=("fid_h", "fid_b", "diversity", "beat_align"),
    beats_ref="motioncraft_trajectory.beats:feature_beats",
    metric_refs=("motioncraft_trajectory.metrics:SignalSpeedCorrelation",),
    input_suffixes=(".npy", ".csv"),
    branch=BranchDefaults(num_blocks=2, cond_dim=128),
)
