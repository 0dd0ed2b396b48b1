"""MC-Bench evaluation: metrics (:mod:`.metrics`), FID_B/FID_H motion features (:mod:`.features`), the
text–motion retrieval evaluator (:mod:`.evaluator`) and its training (:mod:`.training`).

Attributes load lazily so importing this package stays cheap.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from motioncraft._lazy import lazy_exports

_LAZY = {
    "BeatAlignmentScore": "motioncraft.evaluation.metrics",
    "Diversity": "motioncraft.evaluation.metrics",
    "FaceL2": "motioncraft.evaluation.metrics",
    "FrechetDistance": "motioncraft.evaluation.metrics",
    "MultimodalDistance": "motioncraft.evaluation.metrics",
    "RPrecision": "motioncraft.evaluation.metrics",
    "FEATURE_SETS": "motioncraft.evaluation.features",
    "body_features": "motioncraft.evaluation.features",
    "hand_features": "motioncraft.evaluation.features",
    "motion_features": "motioncraft.evaluation.features",
    "DatasetId": "motioncraft.evaluation.evaluator",
    "TextMotionEvaluator": "motioncraft.evaluation.evaluator",
    "dataset_id": "motioncraft.evaluation.evaluator",
    "layout_id": "motioncraft.evaluation.evaluator",
    "load_evaluator": "motioncraft.evaluation.evaluator",
    "save_evaluator": "motioncraft.evaluation.evaluator",
    "EvaluatorModule": "motioncraft.evaluation.training",
    "ExportEvaluator": "motioncraft.evaluation.training",
}

__all__ = sorted(_LAZY)

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.evaluation.evaluator import (  # noqa: F401
        DatasetId,
        TextMotionEvaluator,
        dataset_id,
        layout_id,
        load_evaluator,
        save_evaluator,
    )
    from motioncraft.evaluation.features import (  # noqa: F401
        FEATURE_SETS,
        body_features,
        hand_features,
        motion_features,
    )
    from motioncraft.evaluation.metrics import (  # noqa: F401
        BeatAlignmentScore,
        Diversity,
        FaceL2,
        FrechetDistance,
        MultimodalDistance,
        RPrecision,
    )
    from motioncraft.evaluation.training import EvaluatorModule, ExportEvaluator  # noqa: F401


__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
