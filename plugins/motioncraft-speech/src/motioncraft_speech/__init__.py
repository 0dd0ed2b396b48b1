"""MotionCraft speech modality: prosody features from raw audio and the speech control branch.

Importing this package is cheap (no torch): the registry reads :data:`motioncraft_speech.spec.SPEC`
and imports the feature extractor, encoder and dataset adapter only when they are used.
"""

__version__ = "0.1.0"
