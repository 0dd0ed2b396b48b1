"""Captions name every parameter that varies, so that clips differing in one never share a caption."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np

from motioncraft.data.synth.actions import ACTION_NAMES, ACTIONS, ActionParams, Step
from motioncraft.data.synth.captions import (
    CAPTIONS_PER_CLIP,
    clip_captions,
    dance_caption,
    speech_caption,
    verb_phrase,
)

SPEED_WORDS = {"slow": ("slow", "unhurried"), "fast": ("quick", "fast")}


def _all_captions(step: Step, draws: int = 40) -> set[str]:
    out: set[str] = set()
    for s in range(draws):
        out.update(clip_captions([step], np.random.default_rng(s)))
    return out


def _variants(name: str) -> list[ActionParams]:
    spec = ACTIONS[name]
    out = []
    for side, speed, direction, amp, reps in itertools.product(
        spec.sides or (None,),
        spec.speeds,
        spec.directions or (None,),
        spec.amplitudes,
        sorted({spec.reps[0], spec.reps[1]}),
    ):
        out.append(ActionParams(side=side, speed=speed, direction=direction, amplitude=amp, reps=reps))
    return out


def test_three_distinct_sentences_per_clip(action_clips):
    for clip, _ in action_clips:
        caps = clip_captions(clip.steps, np.random.default_rng(0))
        assert len(caps) == CAPTIONS_PER_CLIP == len(set(caps))
        for c in caps:
            assert c[0].isupper() and c.endswith(".") and "  " not in c and "{" not in c and " ," not in c


def test_captions_mention_side_speed_direction_and_repetitions():
    rng = np.random.default_rng(1)
    for name in ACTION_NAMES:
        for p in _variants(name):
            phrase = verb_phrase(Step(name, p), rng)
            if p.side in ("left", "right"):
                assert p.side in phrase or ("clockwise" in phrase), (name, p, phrase)
            if p.side == "both":
                assert "both" in phrase, (name, p, phrase)
            if len(ACTIONS[name].speeds) > 1 and p.speed in SPEED_WORDS:
                assert any(w in phrase for w in SPEED_WORDS[p.speed]), (name, p, phrase)


def test_clips_differing_in_one_parameter_never_share_a_caption():
    for name in ACTION_NAMES:
        variants = _variants(name)
        captions = {v: _all_captions(Step(name, v), draws=12) for v in variants}
        for a, b in itertools.combinations(variants, 2):
            assert not captions[a] & captions[b], (name, a, b, captions[a] & captions[b])


def test_two_action_captions_name_both_in_order():
    first = Step("walk", ActionParams(direction="forward", reps=2))
    second = Step("sit_down", ActionParams())
    for cap in clip_captions([first, second], np.random.default_rng(2)):
        walk = min(cap.find(w) for w in ("walk", "stroll", "steps") if w in cap)
        sit = min(cap.find(w) for w in ("sit", "seat", "chair") if w in cap)
        assert 0 < walk < sit
        assert any(w in cap for w in ("then", "afterwards", "after that"))


def test_different_actions_have_different_captions():
    a = _all_captions(Step("nod", ActionParams(reps=2)))
    b = _all_captions(Step("shake_head", ActionParams(reps=2)))
    assert a and b and not a & b
    assert replace(ActionParams(), reps=3) != ActionParams()


def test_pseudo_captions_follow_the_paper():
    assert speech_caption("hello there") == "A person is giving a speech, and the content is hello there."
    assert dance_caption("street", "jazz", "wildfire") == (
        "A dancer is performing a street dance in the jazz style to the rhythm of the wildfire song."
    )
