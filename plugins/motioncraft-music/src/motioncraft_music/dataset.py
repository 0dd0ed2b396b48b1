"""The music modality's dataset adapter: fixed windows of dance with aligned music features.

:class:`MusicWindows` is the core's :class:`~motioncraft.data.windows.ModalityWindows` with the music
modality and the paper's M2D windows (120 frames, stride 30: 4 s clips overlapping by 3 s, FineDance's
setting). The window and stride live in :mod:`motioncraft_music.spec`; the spec's ``dataset_ref``
names this class, and ``MotionDataModule(modality="music")`` and ``motioncraft eval --modality music`` cut
their windows with it.
"""

from __future__ import annotations

from motioncraft.data.windows import ModalityWindows
from motioncraft_music.spec import STRIDE, WINDOW


class MusicWindows(ModalityWindows):
    """Every ``window``-frame window (120) every ``stride`` frames (30) of a store's ``split``, with its music
    features: items are those of :class:`~motioncraft.data.windows.FixedWindows` (``cond["music"]`` ``(T, 35)``).
    """

    modality = "music"
    default_window = WINDOW
    default_stride = STRIDE
