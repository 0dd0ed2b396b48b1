"""Training: LightningModules for stage 1 (text-to-motion) and their callbacks."""

from motioncraft.training.callbacks import ExportModel
from motioncraft.training.diffusion import NonFiniteLossError
from motioncraft.training.optim import cosine_with_warmup
from motioncraft.training.text_to_motion import TextToMotion

__all__ = ["ExportModel", "NonFiniteLossError", "TextToMotion", "cosine_with_warmup"]
from motioncraft.training.control import ControlTraining, ExportBranch, feature_statistics  # noqa: E402

__all__ += ["ControlTraining", "ExportBranch", "feature_statistics"]
