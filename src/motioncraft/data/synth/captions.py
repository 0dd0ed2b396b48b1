"""Captions of the synthetic clips: paraphrase templates with synonyms, and the paper's pseudo-captions.

Every detailed template of an action names each parameter that varies for it (side, speed, direction,
amplitude, repetitions), so clips that differ in a parameter never share their first caption. Text clips get
three captions, like HumanML3D's several annotations, and like those they vary in detail: each caption after
the first is, with probability :data:`TERSE_CHANCE`, a terse one that names only what the action does and
with which side and in which direction ("a person walks forward", "someone waves with the right hand"),
leaving out counts, speed and amplitude. Without them every walking caption named its steps, and a model
trained on them learnt the word "steps", not "walks", as the cue to travel (benchmarks/RESULTS.md, "Why the
walker does not walk"; varying the detail alone did not teach it "walks"). Speech and music sequences get the
paper's rule-based pseudo-captions.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from types import MappingProxyType

import numpy as np

from motioncraft.data.synth.actions import ACTIONS, ActionParams, Step

CAPTIONS_PER_CLIP = 3
#: the chance that a caption after a clip's first is terse (no counts, speed or amplitude)
TERSE_CHANCE = 0.5

_SUBJECTS = ("a person", "someone", "a man", "a woman", "the person", "a figure", "a human")
_SPEED = MappingProxyType(
    {
        "slow": ("slowly", "at a slow pace", "unhurriedly"),
        "normal": ("",),
        "fast": ("quickly", "fast", "at a fast pace"),
    }
)
# amplitude words fit each action's templates ("a deep squat", "jumps high", "a low kick")
_AMPLITUDE: Mapping[str, Mapping[str, tuple[str, ...]]] = MappingProxyType(
    {
        "jump": {"small": ("a little", "low"), "normal": ("",), "large": ("high", "very high")},
        "squat": {"small": ("shallow", "half"), "normal": ("",), "large": ("deep", "full")},
        "kick": {"small": ("low",), "normal": ("",), "large": ("high",)},
        "bow": {"small": ("slight", "small"), "normal": ("",), "large": ("deep", "low")},
    }
)
_TIMES = MappingProxyType(
    {
        1: ("once",),
        2: ("twice", "two times"),
        3: ("three times", "thrice"),
        4: ("four times",),
        5: ("five times",),
        6: ("six times",),
        7: ("seven times",),
    }
)
_COUNT = MappingProxyType(
    dict(
        enumerate(
            ("zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten", "eleven", "twelve")
        )
    )
)
_HAND = MappingProxyType(
    {
        "left": ("with the left hand", "with their left hand", "using the left arm"),
        "right": ("with the right hand", "with their right hand", "using the right arm"),
        "both": ("with both hands", "with both arms", "using both hands"),
    }
)
_ARM = MappingProxyType(
    {
        "left": ("the left arm", "their left arm"),
        "right": ("the right arm", "their right arm"),
        "both": ("both arms", "both of their arms"),
    }
)
_LEG = MappingProxyType(
    {
        "left": ("the left leg", "their left foot", "the left foot"),
        "right": ("the right leg", "their right foot", "the right foot"),
    }
)
_SIDEWAYS = MappingProxyType({"left": ("to the left", "leftward"), "right": ("to the right", "rightward")})
_TURN = MappingProxyType(
    {"left": ("to the left", "left", "counterclockwise"), "right": ("to the right", "right", "clockwise")}
)

# Per action: verb-phrase templates. Slots: {speed} {times} {n} {n_steps} {hand} {arm} {leg} {turn} {sideways}
# {amp} {dir} (action-specific phrases below). Empty slots collapse, so every template must still read well,
# and every template names each parameter its action varies.
_TEMPLATES: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {
        "walk": (
            "walks {dir} {speed} for {n_steps} steps",
            "takes {n_steps} steps {dir} {speed}",
            "strolls {dir} {speed}, {n_steps} steps",
        ),
        "run": (
            "runs forward {speed} for {n_steps} strides",
            "jogs ahead {speed}, {n_steps} strides",
            "runs {n_steps} strides forward {speed}",
        ),
        "turn": ("turns {dir} {turn} {speed}", "rotates {dir} {turn} {speed}", "pivots {dir} {turn} {speed}"),
        "spin": ("spins around {turn} {speed}", "does a full spin {turn} {speed}", "twirls {turn} {speed}"),
        "jump": ("jumps {amp} {dir} {times}", "hops {amp} {dir} {times}", "leaps {amp} {dir} {times}"),
        "squat": (
            "does a {amp} squat {times} {speed}",
            "goes down into a {amp} squat {times} {speed}",
            "bends the knees into a {amp} squat {times} {speed}",
        ),
        "kick": (
            "kicks {amp} with {leg} {times}",
            "does a {amp} kick with {leg} {times}",
            "kicks forward {amp} using {leg} {times}",
        ),
        "punch": (
            "punches {hand} {times} {speed}",
            "throws {n} punches {hand} {speed}",
            "boxes {hand} {times} {speed}",
        ),
        "wave": (
            "waves {hand} {times} {speed}",
            "waves hello {hand} {speed}, {times}",
            "raises and waves {hand} {times} {speed}",
        ),
        "clap": ("claps {times} {speed}", "claps their hands {times} {speed}", "applauds {speed}, clapping {times}"),
        "raise_arms": (
            "raises {arm} {dir} {speed}",
            "lifts {arm} {dir} {speed} and lowers it again",
            "puts {arm} {dir} {speed}",
        ),
        "bow": (
            "makes a {amp} bow {times} {speed}",
            "takes a {amp} bow {times} {speed}",
            "bends forward in a {amp} bow {times} {speed}",
        ),
        "sit_down": ("sits down {speed}", "takes a seat {speed}", "lowers themself onto a chair {speed}"),
        "stand_up": ("stands up {speed}", "gets up from a chair {speed}", "rises from sitting {speed}"),
        "side_step": (
            "steps sideways {sideways} {n_steps} times {speed}",
            "side-steps {sideways} {speed}, {n_steps} steps",
            "shuffles {n_steps} steps {sideways} {speed}",
        ),
        "stretch": ("stretches {dir}", "does a stretch {dir}", "reaches up and stretches {dir}"),
        "point": ("points {dir} {hand}", "points {dir} using {arm}", "extends {arm} and points {dir}"),
        "crouch_walk": (
            "walks forward crouching {speed} for {n_steps} steps",
            "sneaks forward in a crouch {speed}, {n_steps} steps",
            "takes {n_steps} steps ahead bent low {speed}",
        ),
        "jumping_jacks": (
            "does {n} jumping jacks {speed}",
            "performs jumping jacks {times} {speed}",
            "does star jumps {times} {speed}",
        ),
        "lunge": (
            "lunges forward with {leg} {times} {speed}",
            "does a lunge with {leg} {times} {speed}",
            "steps into a lunge with {leg} {times} {speed}",
        ),
        "nod": ("nods {times} {speed}", "nods their head {times} {speed}", "nods yes {times} {speed}"),
        "shake_head": (
            "shakes their head {times} {speed}",
            "shakes the head no {times} {speed}",
            "turns the head from side to side {times} {speed}",
        ),
        "march": (
            "marches in place {times} {speed}",
            "marches on the spot lifting the knees {times} {speed}",
            "does {n} high-knee marches in place {speed}",
        ),
        "throw": (
            "throws something {hand} {times}",
            "makes an overhand throw {hand} {times}",
            "throws a ball {hand} {times}",
        ),
        "hop": (
            "hops on {leg} {times} {speed}",
            "hops {times} on one leg, {leg}, {speed}",
            "balances on {leg} and hops {times} {speed}",
        ),
        "arm_circles": (
            "circles {arm} {dir} {times} {speed}",
            "makes {dir} arm circles with {arm} {times} {speed}",
            "rotates {arm} in {dir} circles {times} {speed}",
        ),
    }
)

# Per action: terse verb phrases, naming only the side and the direction (what a person says without counting)
_TERSE: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {
        "walk": ("walks {dir}", "strolls {dir}", "is walking {dir}"),
        "run": ("runs forward", "jogs ahead", "is running forward"),
        "turn": ("turns {dir} {turn}", "rotates {dir} {turn}"),
        "spin": ("spins around {turn}", "twirls {turn}"),
        "jump": ("jumps {dir}", "leaps {dir}"),
        "squat": ("squats", "does a squat", "squats down"),
        "kick": ("kicks with {leg}", "does a kick with {leg}"),
        "punch": ("punches {hand}", "throws punches {hand}", "boxes {hand}"),
        "wave": ("waves {hand}", "waves hello {hand}"),
        "clap": ("claps", "claps their hands"),
        "raise_arms": ("raises {arm} {dir}", "lifts {arm} {dir}"),
        "bow": ("bows", "takes a bow", "makes a bow"),
        "sit_down": ("sits down", "takes a seat"),
        "stand_up": ("stands up", "gets up"),
        "side_step": ("steps sideways {sideways}", "side-steps {sideways}"),
        "stretch": ("stretches {dir}", "does a stretch {dir}"),
        "point": ("points {dir} {hand}", "points {dir} using {arm}"),
        "crouch_walk": ("walks forward crouching", "sneaks forward in a crouch"),
        "jumping_jacks": ("does jumping jacks", "does star jumps"),
        "lunge": ("lunges forward with {leg}", "does a lunge with {leg}"),
        "nod": ("nods", "nods their head"),
        "shake_head": ("shakes their head", "shakes the head no"),
        "march": ("marches in place", "marches on the spot"),
        "throw": ("throws something {hand}", "throws a ball {hand}"),
        "hop": ("hops on {leg}", "hops on one leg, {leg}"),
        "arm_circles": ("circles {arm} {dir}", "makes {dir} arm circles with {arm}"),
    }
)

# direction phrases per action
_DIRECTIONS: Mapping[str, Mapping[str, tuple[str, ...]]] = MappingProxyType(
    {
        "walk": {
            "forward": ("forward", "ahead", "straight forward"),
            "backward": ("backward", "backwards", "in reverse"),
            "circle_left": ("in a circle to the left", "in a counterclockwise circle"),
            "circle_right": ("in a circle to the right", "in a clockwise circle"),
        },
        "turn": {
            "quarter": ("ninety degrees", "a quarter of a circle"),
            "around": ("all the way around", "half a circle"),
        },
        "jump": {"in_place": ("in place", "on the spot"), "forward": ("forward", "ahead")},
        "raise_arms": {
            "up": ("up above the head", "overhead", "straight up"),
            "forward": ("forward to shoulder height", "out in front"),
        },
        "stretch": {
            "up": ("upward with both arms overhead", "up towards the sky"),
            "left": ("to the left side", "leaning to the left"),
            "right": ("to the right side", "leaning to the right"),
        },
        "point": {
            "forward": ("forward", "straight ahead"),
            "left": ("to the left", "towards the left"),
            "right": ("to the right", "towards the right"),
            "up": ("upward", "up at the sky"),
        },
        "arm_circles": {"forward": ("forward",), "backward": ("backward",)},
    }
)


def _pick(rng: np.random.Generator, options: Sequence[str]) -> str:
    return options[int(rng.integers(len(options)))]


def _steps_of(step: Step) -> int:
    reps = step.params.reps
    return {
        "walk": 2 * reps + (2 if step.params.direction in ("circle_left", "circle_right") else 0),
        "run": 2 * reps,
        "crouch_walk": 2 * reps,
        "side_step": reps,
    }.get(step.action, reps)


def verb_phrase(step: Step, rng: np.random.Generator, terse: bool = False) -> str:
    """One paraphrase of ``step`` as a verb phrase ("waves with the left hand twice"; ``terse``: "waves with
    the left hand")."""
    p: ActionParams = step.params
    spec = ACTIONS[step.action]
    side = p.side or ""
    slots = {
        "speed": _pick(rng, _SPEED[p.speed]) if len(spec.speeds) > 1 else "",
        "amp": _pick(rng, _AMPLITUDE[step.action][p.amplitude]) if len(spec.amplitudes) > 1 else "",
        "times": _pick(rng, _TIMES[p.reps]) if spec.reps[1] > 1 else "",
        "n": _COUNT[p.reps],
        "n_steps": _COUNT.get(_steps_of(step), str(_steps_of(step))),
        "hand": _pick(rng, _HAND[side]) if side in _HAND else "",
        "arm": _pick(rng, _ARM[side]) if side in _ARM else "",
        "leg": _pick(rng, _LEG[side]) if side in _LEG else "",
        "turn": _pick(rng, _TURN[side]) if side in _TURN else "",
        "sideways": _pick(rng, _SIDEWAYS[side]) if side in _SIDEWAYS else "",
        "dir": _pick(rng, _DIRECTIONS[step.action][p.direction]) if p.direction else "",
    }
    text = _pick(rng, (_TERSE if terse else _TEMPLATES)[step.action]).format(**slots)
    return " ".join(text.replace(" ,", ",").split()).strip(" ,")


_JOINERS = (
    "{s} {a} and then {b}",
    "{s} {a} and {b}",
    "{s} {a}, then {b}",
    "{s} first {a} and afterwards {b}",
    "{s} {a}, and after that {b}",
)


def clip_captions(steps: Sequence[Step], rng: np.random.Generator, k: int = CAPTIONS_PER_CLIP) -> list[str]:
    """``k`` different captions of a clip of one or two actions: the first detailed, each other one terse with
    probability :data:`TERSE_CHANCE`."""
    out: list[str] = []
    for _ in range(8 * k):
        subject = _pick(rng, _SUBJECTS)
        terse = bool(out) and bool(rng.random() < TERSE_CHANCE)
        phrases = [verb_phrase(s, rng, terse) for s in steps]
        if len(phrases) == 1:
            text = f"{subject} {phrases[0]}"
        else:
            text = _pick(rng, _JOINERS).format(s=subject, a=phrases[0], b=phrases[1])
        text = " ".join(text.split())
        text = text[0].upper() + text[1:] + "."
        if text not in out:
            out.append(text)
        if len(out) == k:
            break
    return out


def speech_caption(transcript: str) -> str:
    """The paper's pseudo-caption of a speech sequence."""
    return f"A person is giving a speech, and the content is {transcript}."


def dance_caption(genre: str, style: str, song: str) -> str:
    """The paper's pseudo-caption of a dance sequence."""
    return f"A dancer is performing a {genre} dance in the {style} style to the rhythm of the {song} song."
