"""A clip's first caption names every parameter that varies, so that clips differing in one never share it; the
others may be terse (side and direction only), as people describe motion."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np

from motioncraft.data.synth.actions import ACTION_NAMES, ACTIONS, ActionParams, Step
from motioncraft.data.synth.captions import (
    _COUNT,
    _SPEED,
    _TIMES,
    CAPTIONS_PER_CLIP,
    TERSE_CHANCE,
    clip_captions,
    dance_caption,
    speech_caption,
    verb_phrase,
)

SPEED_WORDS = {"slow": ("slow", "unhurried"), "fast": ("quick", "fast")}


def _all_captions(step: Step, draws: int = 40) -> set[str]:
    """Every detailed caption of ``step`` (the first of each clip) over ``draws`` seeds."""
    return {clip_captions([step], np.random.default_rng(s))[0] for s in range(draws)}


def _count_or_speed_words() -> set[str]:
    words = {w for options in _TIMES.values() for w in options} | set(_COUNT.values())
    words |= {w for options in _SPEED.values() for w in options if w}
    return words - {"zero", "one"}  # "one" also reads "hops on one leg"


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


def test_terse_captions_name_side_and_direction_but_no_count_or_speed():
    rng = np.random.default_rng(3)
    quantities = _count_or_speed_words()
    for name in ACTION_NAMES:
        for p in _variants(name):
            phrase = verb_phrase(Step(name, p), rng, terse=True)
            assert "{" not in phrase and "  " not in phrase, (name, p, phrase)
            assert not any(f" {w} " in f" {phrase} ".replace(",", " ") for w in quantities), (name, p, phrase)
            if p.side in ("left", "right"):
                assert p.side in phrase or "clockwise" in phrase, (name, p, phrase)
            if p.side == "both":
                assert "both" in phrase, (name, p, phrase)
    walk = verb_phrase(Step("walk", ActionParams(direction="forward", reps=3, speed="fast")), rng, terse=True)
    assert "step" not in walk and any(w in walk for w in ("forward", "ahead"))


def test_the_first_caption_is_detailed_and_about_the_chance_of_the_others_is_terse():
    step = Step("walk", ActionParams(direction="forward", reps=3))
    firsts, terse, others = 0, 0, 0
    for seed in range(200):
        caps = clip_captions([step], np.random.default_rng(seed))
        firsts += "six steps" in caps[0]
        for cap in caps[1:]:
            others += 1
            terse += "steps" not in cap
    assert firsts == 200
    assert abs(terse / others - TERSE_CHANCE) < 0.1, terse / others
