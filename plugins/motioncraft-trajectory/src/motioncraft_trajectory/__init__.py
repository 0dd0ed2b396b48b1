"""MotionCraft modality plugin ``trajectory``: the body follows a requested root path on the ground plane.

The condition is the root's path, ``(x, z, sin yaw, cos yaw)`` a frame at 30 Hz: for training derived from each
dataset's own motion (:mod:`.dataset`), for generation read from a CSV path file (:mod:`.features`). The encoder
re-expresses every window's path in that window's own frame (its first frame at the origin facing +Z), the
canonical frame the backbone generates in (``motioncraft.motion.representation``).

Importing this package is cheap (no torch): the registry reads ``spec.SPEC`` and imports
the feature extractor, encoder and dataset adapter only when they are used.
"""

__version__ = "0.1.0"
