"""MotionCraft modality plugin trajectory.

root-path control: the body follows a ground-plane path (x, z, heading) given as a CSV.

Importing this package is cheap (no torch): the registry reads ``spec.SPEC`` and imports
the feature extractor, encoder and dataset adapter only when they are used.
"""

__version__ = "0.1.0"
