"""MC-Bench metrics as DDP-safe ``torchmetrics.Metric`` subclasses; each ``compute()`` returns a dict that
includes the sample counts behind the figure (report them with it, docs/design.md §8). :mod:`.sanity` holds the
motion-sanity metrics (root travel and jitter, angular speed, jerk, foot skating, foot lift, penetration, motion energy)."""

from motioncraft.evaluation.metrics.beat_alignment import (
    BODY_JOINTS,
    BeatAlignmentScore,
    beat_alignment_scores,
    beats_from_times,
    kinematic_beats,
)
from motioncraft.evaluation.metrics.diversity import Diversity, diversity
from motioncraft.evaluation.metrics.face import FaceL2
from motioncraft.evaluation.metrics.fid import FrechetDistance, frechet_distance, gaussian_stats
from motioncraft.evaluation.metrics.r_precision import MultimodalDistance, RPrecision, retrieval_ranks
from motioncraft.evaluation.metrics.sanity import (
    BodyAngularSpeed,
    FootLift,
    FootSkatingRatio,
    GroundPenetration,
    JointJerk,
    MotionEnergyRatio,
    RootBob,
    RootJitter,
    RootStep,
    RootTravel,
)

__all__ = [
    "BODY_JOINTS",
    "BeatAlignmentScore",
    "BodyAngularSpeed",
    "Diversity",
    "FaceL2",
    "FootLift",
    "FootSkatingRatio",
    "FrechetDistance",
    "GroundPenetration",
    "JointJerk",
    "MotionEnergyRatio",
    "MultimodalDistance",
    "RPrecision",
    "RootBob",
    "RootJitter",
    "RootStep",
    "RootTravel",
    "beat_alignment_scores",
    "beats_from_times",
    "diversity",
    "frechet_distance",
    "gaussian_stats",
    "kinematic_beats",
    "retrieval_ranks",
]
