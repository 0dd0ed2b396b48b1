"""Converters from the MC-Bench source datasets to MotionCraft datasets (``motioncraft data build NAME``).

- :mod:`.humanml3d`: HumanML3D texts over AMASS SMPL-X motions (text-to-motion);
- :mod:`.beat2`: BEAT2 speech, SMPL-X + FLAME motion and transcripts (speech-to-gesture);
- :mod:`.finedance`: FineDance dances, music and genre labels (music-to-dance);
- :mod:`.folder`: a folder of the user's own motion files (npz, SMPL-X BVH) with captions and audio.

Each module documents the source layout it expects and has a ``build(out_dir, *, src, ...)`` function
registered in :data:`motioncraft.data.builders.BUILDERS`. All of them check the whole source copy first and
report every missing file in one error, write through :class:`~motioncraft.data.store.DatasetWriter` (so an
interrupted build resumes and never leaves a dataset that loads half-written), and record what they skipped
in the manifest under ``conversion``. Users download the sources under their own licences; nothing of
them ships with MotionCraft. Modules import lazily: importing this package loads none of them.
"""

from __future__ import annotations

CONVERTERS: tuple[str, ...] = ("humanml3d", "beat2", "finedance", "folder")
