"""A synthetic whole-body benchmark that ships with the library: no download, built in under a minute.

Procedurally generated SMPL-X motion in the MC-Bench layout (30 fps, 322 values a frame) with body,
fingers, jaw, face expression, root trajectory and body shape, paired with text captions, speech audio
and music audio. It is a **synthetic benchmark, not a substitute for MC-Bench**: it exists so that the
quick start and the test suite can train and evaluate every part of MotionCraft on something real-shaped,
with condition-to-motion relations that are learnable and measurable:

- text clips: 26 parameterised actions (side, speed, direction, amplitude, repetitions) alone or two in a
  row, walking four times as often as any other action and mostly forward, as in real captions, with three
  paraphrased captions: the first names every parameter, the others may be terse ("a person
  walks forward") as people's are (:mod:`.actions`, :mod:`.captions`);
- speech: speech-like audio whose stressed syllables carry beat gestures and head nods, with the jaw
  opening in proportion to the audio energy (:mod:`.audio`, :mod:`.gestures`);
- music: six genres at 80-160 BPM, each with its own dance moves whose hits fall on the beats
  (:mod:`.audio`, :mod:`.dance`).

Build it with :func:`build_synth` (``motioncraft data build synth``).
"""

from motioncraft.data.synth.build import build_synth, generate

__all__ = ["build_synth", "generate"]
