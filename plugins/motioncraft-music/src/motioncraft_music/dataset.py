"""The music modality's dataset adapter: fixed windows of dance with aligned music features.

:class:`MusicWindows` is the core's :class:`~motioncraft.data.windows.ModalityWindows` with the music
modality and the paper's M2D windows (120 frames, stride 30: 4 s clips overlapping by 3 s, FineDance's
setting). ``MotionDataModule(task="m2d")`` builds the same windows; this class is what the plugin spec's
``dataset_ref`` names, for code that works from a spec.
"""

from __future__ import annotations

from motioncraft.data.windows import ModalityWindows

#: the paper's M2D window and stride, in motion frames (30 fps)
WINDOW = 120
STRIDE = 30


class MusicWindows(ModalityWindows):
    """Every ``window``-frame window (120) every ``stride`` frames (30) of a store's ``split``, with its music
    features: items are those of :class:`~motioncraft.data.windows.FixedWindows` (``cond["music"]`` ``(T, 35)``).
    """

    modality = "music"
    default_window = WINDOW
    default_stride = STRIDE
