"""The music modality's dataset adapter: fixed windows of dance with aligned music features.

:class:`MusicWindows` is the core's :class:`~motioncraft.data.windows.FixedWindows` with the music
modality and the paper's M2D windows (120 frames, stride 30: 4 s clips overlapping by 3 s, FineDance's
setting). ``MotionDataModule(task="m2d")`` builds the same windows; this class is what the plugin spec's
``dataset_ref`` names, for code that works from a spec.
"""

from __future__ import annotations

from motioncraft.data.stats import Normalizer
from motioncraft.data.store import MotionStore
from motioncraft.data.windows import FixedWindows

#: the paper's M2D window and stride, in motion frames (30 fps)
WINDOW = 120
STRIDE = 30


class MusicWindows(FixedWindows):
    """Every ``window``-frame window every ``stride`` frames of a store's ``split``, with its music features.

    Items are those of :class:`FixedWindows` (``cond["music"]`` ``(T, 35)``, ``cond_mask["music"]``).
    """

    def __init__(
        self,
        store: MotionStore,
        split: str,
        window: int = WINDOW,
        stride: int = STRIDE,
        *,
        train: bool | None = None,
        normalizer: Normalizer | None = None,
        normalize: bool = True,
    ):
        super().__init__(store, split, "music", window, stride, train=train, normalizer=normalizer, normalize=normalize)
