"""The ModalitySpec of the trajectory modality (plain data, no torch)."""

from __future__ import annotations

from motioncraft.plugins.spec import BranchDefaults, ModalitySpec
from motioncraft_trajectory import __version__

#: the plugin API version this package was written against
API_VERSION = 2
#: the modality's name: entry point, recipes, dataset feature track and branch all use it
NAME = "trajectory"
#: x, z (metres, ground plane), sin and cos of the heading (yaw about +Y, 0 facing +Z)
FEATURE_DIM = 4
#: one path sample per motion frame
FEATURE_RATE = 30.0
#: training and evaluation window and stride, in motion frames: 4 s windows every second (the quick start's
#: backbone generates at most 120 frames at once)
WINDOW = 120
STRIDE = 30

SPEC = ModalitySpec(
    name=NAME,
    api_version=API_VERSION,
    version=__version__,
    description="root-path control: the body follows a ground-plane path (x, z[, yaw]) from a CSV",
    feature_dim=FEATURE_DIM,
    feature_rate=FEATURE_RATE,
    extractor_ref="motioncraft_trajectory.features:extract_features",
    encoder_ref="motioncraft_trajectory.encoder:TrajectoryEncoder",
    dataset_ref="motioncraft_trajectory.dataset:TrajectoryWindows",
    recipes="motioncraft_trajectory:recipes",
    window=WINDOW,
    stride=STRIDE,
    metrics=("fid_h", "fid_b", "diversity"),
    metric_refs=("motioncraft_trajectory.metrics:RootPathError",),
    title="Trajectory-to-Motion",
    input_suffixes=(".csv", ".npy"),
    # the path moves the whole body: no local parts to unfreeze. Guidance 6, not the core's 2.5: beside a prompt that
    # does not walk, the recipe's branch covered 38 % of the requested distance at 2.5 and 85 % at 6 (107 % at 6 on
    # today's quick-start backbone)
    # (benchmarks/RESULTS.md, "Trajectory control branch", "On the walking backbone")
    branch=BranchDefaults(num_blocks=2, cond_dim=128, guidance=6.0),
)
