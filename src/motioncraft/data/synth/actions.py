"""The parameterised action vocabulary of the synthetic text-to-motion clips.

Each action turns :class:`ActionParams` (side, speed, direction, amplitude, repetitions) into channel
tracks (see :mod:`.body`); the pelvis height and the distance travelled come from the legs through foot
contact, so a squat lowers the pelvis and a walk advances as far as its steps reach. Every action starts
and ends in a standing rest pose (``sit_down`` ends, and ``stand_up`` starts, seated) and eases in and out,
so two actions can be joined into one clip (:func:`make_clip`). Angles are written in degrees (``* D``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from types import MappingProxyType

import numpy as np

from motioncraft.data.synth.body import Tracks
from motioncraft.data.synth.tracks import CHANNELS, Keys, add, concat, ease, envelope, phase, smooth_noise

D = math.pi / 180.0
MIN_FRAMES = 40
MAX_FRAMES = 196

#: Duration multiplier of each speed.
SPEEDS: Mapping[str, float] = MappingProxyType({"slow": 1.45, "normal": 1.0, "fast": 0.7})
#: Size multiplier of each amplitude.
AMPLITUDES: Mapping[str, float] = MappingProxyType({"small": 0.6, "normal": 1.0, "large": 1.3})
_LEG = 0.85  # hip-to-floor length of a typical leg, metres
_PREFIX = {"left": "l", "right": "r"}

#: The seated pose ``sit_down`` ends in and ``stand_up`` starts from.
SEATED: Mapping[str, float] = MappingProxyType(
    {
        "l_hip_flex": 88 * D,
        "r_hip_flex": 88 * D,
        "l_knee": 92 * D,
        "r_knee": 92 * D,
        "l_ankle": -4 * D,
        "r_ankle": -4 * D,
        "l_hip_abd": 8 * D,
        "r_hip_abd": 8 * D,
        "spine_bend": 8 * D,
        "l_sh_flex": 30 * D,
        "r_sh_flex": 30 * D,
        "l_elbow": 55 * D,
        "r_elbow": 55 * D,
    }
)


@dataclass(frozen=True)
class ActionParams:
    """How one action is performed. ``side`` is ``left``/``right``/``both`` where the action has one."""

    side: str | None = None
    speed: str = "normal"
    direction: str | None = None
    amplitude: str = "normal"
    reps: int = 1

    def as_dict(self) -> dict[str, object]:
        return {
            "side": self.side,
            "speed": self.speed,
            "direction": self.direction,
            "amplitude": self.amplitude,
            "reps": self.reps,
        }


ActionFn = Callable[[ActionParams, "_Style"], tuple[Tracks, int]]


@dataclass(frozen=True)
class ActionSpec:
    """One vocabulary entry: its generator and the parameter values it accepts."""

    name: str
    generate: ActionFn
    sides: tuple[str, ...] = ()
    directions: tuple[str, ...] = ()
    #: relative chances of ``directions`` (equal when empty)
    direction_weights: tuple[float, ...] = ()
    reps: tuple[int, int] = (1, 1)
    speeds: tuple[str, ...] = ("normal",)
    amplitudes: tuple[str, ...] = ("normal",)
    start: str = "stand"
    end: str = "stand"

    def sample(self, rng: np.random.Generator) -> ActionParams:
        """Random parameters within this action's ranges."""
        p = np.asarray(self.direction_weights, float) / sum(self.direction_weights) if self.direction_weights else None
        return ActionParams(
            side=str(rng.choice(self.sides)) if self.sides else None,
            speed=str(rng.choice(self.speeds)),
            direction=str(rng.choice(self.directions, p=p)) if self.directions else None,
            amplitude=str(rng.choice(self.amplitudes)),
            reps=int(rng.integers(self.reps[0], self.reps[1] + 1)),
        )


@dataclass
class _Style:
    """Per-clip variation: timing and size jitter plus the random source."""

    rng: np.random.Generator
    tempo: float = 1.0
    size: float = 1.0

    def dur(self, frames: float, p: ActionParams) -> float:
        return frames * SPEEDS[p.speed] * self.tempo

    def amp(self, p: ActionParams) -> float:
        return AMPLITUDES[p.amplitude] * self.size


def _sides(p: ActionParams) -> list[str]:
    return ["l", "r"] if p.side in (None, "both") else [_PREFIX[p.side]]


def _lr(prefix: str, **values: float) -> dict[str, float]:
    return {f"{prefix}_{k}": v for k, v in values.items()}


def _both(**values: float) -> dict[str, float]:
    return _lr("l", **values) | _lr("r", **values)


def _rest(*names: str) -> dict[str, float]:
    return {n: CHANNELS[n] for n in names}


def _rest_arms(*prefixes: str) -> dict[str, float]:
    joints = ("sh_abd", "sh_flex", "sh_horiz", "sh_twist", "elbow", "wrist", "grip", "point", "spread")
    return _rest(*(f"{s}_{j}" for s in prefixes for j in joints))


_REST_LEGS = _rest(*(f"{s}_{j}" for s in "lr" for j in ("hip_flex", "hip_abd", "hip_rot", "knee", "ankle")))
_REST_TRUNK = _rest(
    "spine_bend", "spine_side", "spine_twist", "neck_nod", "neck_shake", "neck_tilt", "root_pitch", "root_roll"
)
REST: Mapping[str, float] = MappingProxyType(_rest_arms("l", "r") | _REST_LEGS | _REST_TRUNK)


# ------------------------------------------------------------------------------------------------ locomotion
def _gait(
    n: int,
    start: float,
    cycles: int,
    period: float,
    *,
    hip: float,
    knee: float,
    arm: float,
    stride: float,
    backward: bool = False,
    elbow: float = 0.3,
) -> dict[str, np.ndarray]:
    """Offsets of alternating leg and arm swing for ``cycles`` gait cycles from frame ``start`` (eased in/out).

    The body travels ``stride`` metres a cycle at an even pace; foot locking is released meanwhile, since the
    steady pace of a gait is better than the lurches of locking onto a swinging leg.
    """
    stop = start + cycles * period
    env = envelope(n, start - period * 0.25, stop + period * 0.25, period * 0.5)
    ph = phase(n, start, period)
    toe_off = np.pi / 2 if backward else -np.pi / 2  # the swing starts when the thigh turns the travel way
    out: dict[str, np.ndarray] = {}
    for s, offset in (("l", 0.0), ("r", np.pi)):
        p = ph + offset
        u = np.mod(p - toe_off, 2 * np.pi) / np.pi  # 0..1 swing, 1..2 stance
        swing = np.sin(np.pi * np.clip(u / 0.92, 0.0, 1.0) ** 1.3)  # the knee folds late so the foot clears
        # heel-off: the trailing foot rises onto its toes until the other heel has landed
        push = np.where(u >= 1.5, ease((u - 1.5) / 0.5), 1.0 - ease(u / 0.5))
        hip_angle = hip * np.arcsin(0.96 * np.sin(p)) / np.arcsin(0.96)  # an even pace with soft turns
        out[f"{s}_hip_flex"] = env * hip_angle
        out[f"{s}_knee"] = env * knee * swing
        # the foot is kept level, lifts its toes while swinging and pushes off with them at the end of stance
        out[f"{s}_ankle"] = env * ((1.0 - swing) * hip_angle - 15 * D * swing + 25 * D * push)
        out[f"{s}_sh_flex"] = -env * arm * np.sin(p)
        out[f"{s}_elbow"] = env * elbow * (1.0 - np.sin(p)) / 2.0
    out["spine_twist"] = env * 4 * D * np.sin(ph)
    out["root_roll"] = env * 2 * D * np.sin(ph)
    out["plant"] = -env
    out["fwd"] = np.cumsum(env) * (stride / period)
    return out


def _stride(hip: float, scale: float = 1.0) -> float:
    """Distance of one gait cycle (two steps) for a hip swing of +-``hip`` radians."""
    return 4.0 * _LEG * math.sin(hip) * scale


def walk(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    circle = p.direction in ("circle_left", "circle_right")
    cycles = p.reps + (1 if circle else 0)
    period = st.dur(34, p)
    lead, tail = 8, 10
    n = int(lead + cycles * period + tail)
    backward = p.direction == "backward"
    amp = (18 if backward else 25) * D * st.size
    stride = _stride(amp, 0.7) * (-1.0 if backward else 1.0)
    tracks = add(
        {},
        n,
        **_gait(n, lead, cycles, period, hip=amp, knee=60 * D, arm=16 * D * st.size, stride=stride, backward=backward),
    )
    if circle:
        turn = 2 * np.pi * (1 if p.direction == "circle_left" else -1)
        tracks["yaw"] = Keys().to(lead).to(cycles * period, yaw=turn).render(n)["yaw"]
    return tracks, n


def run(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    cycles = p.reps
    period = st.dur(25, p)
    lead, tail = 10, 12
    n = int(lead + cycles * period + tail)
    form = _both(elbow=85 * D, sh_flex=0.1, grip=0.6) | {"spine_bend": 8 * D}
    tracks = Keys().pose(lead, form).to(cycles * period).pose(tail, REST).render(n)
    hip = 34 * D * st.size
    add(
        tracks,
        n,
        **_gait(
            n, lead, cycles, period, hip=hip, knee=65 * D, arm=32 * D * st.size, stride=_stride(hip, 0.6), elbow=0.2
        ),
    )
    env = envelope(n, lead, lead + cycles * period, period * 0.5)
    tracks["lift"] = env * 0.035 * (1.0 - np.cos(2 * phase(n, lead, period))) / 2.0
    return tracks, n


def turn(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    sign = 1.0 if p.side == "left" else -1.0
    angle = 180.0 if p.direction == "around" else 90.0
    dur = st.dur(28 if angle == 90 else 44, p)
    lead, tail = 8, 10
    n = int(lead + dur + tail)
    yaw = Keys().to(lead).to(dur, yaw=sign * angle * D).render(n)["yaw"]
    steps = 2 if angle == 90 else 3
    tracks: Tracks = {"yaw": yaw}
    env = envelope(n, lead, lead + dur, dur * 0.25)
    ph = phase(n, lead, 2 * dur / steps)
    first = "l" if sign > 0 else "r"  # the first step is with the leg on the side turned to
    for s, off in ((first, 0.0), ("r" if first == "l" else "l", np.pi)):
        lift = np.clip(np.sin(ph + off), 0, None) ** 2 * env
        tracks[f"{s}_hip_flex"] = 14 * D * lift
        tracks[f"{s}_knee"] = 0.05 + 26 * D * lift
    tracks["spine_twist"] = sign * 6 * D * env
    tracks["neck_shake"] = sign * 10 * D * env
    return tracks, n


def spin(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    sign = 1.0 if p.side == "left" else -1.0
    dur = st.dur(40, p)
    lead, tail = 10, 10
    n = int(lead + dur + tail)
    k = Keys().to(lead * 0.9, **_both(sh_abd=78 * D, elbow=0.15, spread=0.5, grip=0.05))
    k.to(0.1 * lead)
    k.to(dur, yaw=sign * 2 * np.pi)
    k.to(tail * 0.9, **_rest_arms("l", "r"))
    tracks = k.render(n)
    env = envelope(n, lead, lead + dur, dur * 0.2)
    ph = phase(n, lead, dur / 2)
    for s, off in (("l", 0.0), ("r", np.pi)):
        lift = np.clip(np.sin(ph + off), 0, None) ** 2 * env
        tracks[f"{s}_hip_flex"] = 12 * D * lift
        tracks[f"{s}_knee"] = 0.05 + 24 * D * lift
    return tracks, n


def crouch_walk(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    cycles = p.reps
    period = st.dur(40, p)
    lead, tail = 16, 16
    n = int(lead + cycles * period + tail)
    crouch = _both(hip_flex=45 * D, knee=68 * D, ankle=-22 * D, sh_flex=30 * D, elbow=60 * D) | {
        "spine_bend": 28 * D,
        "neck_nod": -10 * D,
    }
    tracks = Keys().hold(3).pose(lead - 3, crouch).to(cycles * period).pose(tail, REST).render(n)
    hip = 14 * D * st.size
    add(
        tracks,
        n,
        **_gait(n, lead, cycles, period, hip=hip, knee=40 * D, arm=10 * D, stride=_stride(hip, 0.88), elbow=0.1),
    )
    return tracks, n


def side_step(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    lead_s = _PREFIX[p.side or "left"]
    trail = "r" if lead_s == "l" else "l"
    k = Keys().hold(8)
    q = st.dur(6, p)
    a = st.size
    for _ in range(p.reps):
        k.to(q, **_lr(lead_s, hip_abd=22 * D * a, knee=22 * D, hip_flex=8 * D), **_lr(trail, knee=8 * D))
        k.to(q, **_lr(lead_s, hip_abd=14 * D * a, knee=0.05, hip_flex=0.0), **_lr(trail, hip_abd=14 * D * a))
        k.to(q, **_lr(trail, hip_abd=8 * D, knee=22 * D, hip_flex=8 * D), **_lr(lead_s, hip_abd=3 * D))
        k.to(q, **_lr(trail, hip_abd=0.04, knee=0.05, hip_flex=0.0), **_lr(lead_s, hip_abd=0.04))
    k.hold(10)
    tracks = k.render()
    return tracks, k.num_frames


# ------------------------------------------------------------------------------------------------ whole body
def jump(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    height = 0.24 * st.amp(p)
    forward = p.direction == "forward"
    flight = 2.0 * math.sqrt(2.0 * height / 9.81) * 30.0
    k = Keys().hold(6)
    flights: list[tuple[float, float]] = []
    crouch = _both(hip_flex=42 * D, knee=78 * D, ankle=-30 * D, sh_flex=-35 * D, elbow=0.3) | {"spine_bend": 25 * D}
    for _ in range(p.reps):
        k.pose(st.dur(12, p), crouch)
        k.to(
            9,
            **_both(hip_flex=5 * D, knee=0.05, ankle=25 * D, sh_flex=110 * D * min(st.amp(p), 1.2)),
            spine_bend=0.0,
            plant=0.0,
        )
        t0 = k.time
        k.to(flight * 0.5, **_both(hip_flex=18 * D, knee=25 * D, ankle=15 * D))
        k.to(flight * 0.5, **_both(hip_flex=12 * D, knee=12 * D, ankle=0.0, sh_flex=60 * D))
        flights.append((t0, k.time))
        k.to(1, plant=1.0)
        k.to(5, **_both(hip_flex=35 * D, knee=60 * D, ankle=-25 * D, sh_flex=40 * D), spine_bend=22 * D)
        k.pose(st.dur(14, p), REST)
        k.hold(4)
    k.hold(4)
    n = k.num_frames
    tracks = k.render(n)
    t = np.arange(n, dtype=np.float64)
    lift = np.zeros(n)
    fwd = np.zeros(n)
    dist = 0.55 * st.amp(p) if forward else 0.0
    for a, b in flights:  # over the (at most three) jumps, not frames
        u = np.clip((t - a) / (b - a), 0.0, 1.0)
        inside = (t > a) & (t < b)
        lift += np.where(inside, 4.0 * height * u * (1.0 - u), 0.0)
        fwd += dist * u
    tracks["lift"] = lift
    if forward:
        tracks["fwd"] = fwd
    return tracks, n


def squat(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    d = min(st.amp(p), 1.15)
    k = Keys().hold(6).to(10, **_both(sh_flex=80 * D, elbow=0.15, grip=0.1))
    down = _both(hip_flex=92 * D * d, knee=118 * D * d, ankle=-28 * D * d) | {"spine_bend": 30 * D * d}
    for _ in range(p.reps):
        k.pose(st.dur(18, p), down).hold(4)
        k.pose(st.dur(18, p), {**_REST_LEGS, "spine_bend": 0.03})
    k.to(12, **_rest_arms("l", "r")).hold(6)
    return k.render(), k.num_frames


def bow(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    th = 38 * D * st.amp(p)
    k = Keys().hold(8)
    for _ in range(p.reps):
        k.to(
            st.dur(20, p),
            root_pitch=0.55 * th,
            spine_bend=0.45 * th,
            neck_nod=12 * D,
            **_both(hip_flex=0.55 * th, sh_flex=th + 0.05),
        )
        k.hold(st.dur(12, p))
        k.pose(st.dur(20, p), {**_REST_TRUNK, **_both(hip_flex=0.0, sh_flex=0.05)})
        k.hold(6)
    k.hold(4)
    return k.render(), k.num_frames


def sit_down(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    k = Keys().hold(8)
    mid = {**{kk: v * 0.55 for kk, v in SEATED.items()}, "spine_bend": 32 * D}
    k.pose(st.dur(20, p), mid)
    k.pose(st.dur(20, p), SEATED)
    k.hold(20)
    return k.render(), k.num_frames


def stand_up(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    k = Keys(SEATED).hold(16)
    k.to(st.dur(12, p), spine_bend=38 * D, **_both(sh_flex=20 * D))
    k.pose(st.dur(14, p), {**{kk: v * 0.5 for kk, v in SEATED.items()}, "spine_bend": 30 * D})
    k.pose(st.dur(16, p), REST)
    k.hold(10)
    return k.render(), k.num_frames


def lunge(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    lead = _PREFIX[p.side or "left"]
    trail = "r" if lead == "l" else "l"
    a = min(st.amp(p), 1.1)
    k = Keys().hold(6).to(10, **_both(sh_abd=35 * D, elbow=95 * D, sh_flex=-10 * D))
    for _ in range(p.reps):
        k.to(st.dur(12, p), **_lr(lead, hip_flex=50 * D, knee=45 * D), **_lr(trail, knee=8 * D))
        k.to(
            st.dur(14, p),
            **_lr(lead, hip_flex=72 * D * a, knee=88 * D * a, ankle=-12 * D),
            **_lr(trail, hip_flex=-16 * D * a, knee=58 * D * a, ankle=28 * D),
        )
        k.hold(6)
        k.to(
            st.dur(12, p),
            **_lr(lead, hip_flex=45 * D, knee=45 * D, ankle=0.0),
            **_lr(trail, hip_flex=0.0, knee=8 * D, ankle=0.0),
        )
        k.to(st.dur(10, p), **_lr(lead, hip_flex=0.0, knee=0.05), **_lr(trail, knee=0.05))
    k.to(10, **_rest_arms("l", "r")).hold(4)
    return k.render(), k.num_frames


def jumping_jacks(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    q = max(st.dur(10, p), 8.0)
    k = Keys().hold(8)
    for _ in range(p.reps):
        k.to(q * 0.5, lift=0.07).to(q * 0.5, lift=0.0)
        k.time -= q
        k.to(q, **_both(hip_abd=17 * D, sh_abd=165 * D, elbow=0.1, spread=0.6, grip=0.0))
        k.to(q * 0.5, lift=0.07).to(q * 0.5, lift=0.0)
        k.time -= q
        k.to(q, **_both(hip_abd=0.04, sh_abd=0.25, elbow=0.2))
    k.to(8, **_rest_arms("l", "r")).hold(6)
    return k.render(), k.num_frames


def march(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    k = Keys().hold(6).to(8, **_both(elbow=88 * D, grip=0.6))
    q = st.dur(9, p)
    for _ in range(p.reps):
        for s, o in (("l", "r"), ("r", "l")):
            k.to(
                q, **_lr(s, hip_flex=68 * D * st.size, knee=85 * D, sh_flex=-25 * D), **_lr(o, sh_flex=35 * D * st.size)
            )
            k.to(q, **_lr(s, hip_flex=0.0, knee=0.05, sh_flex=0.05), **_lr(o, sh_flex=0.05))
    k.to(10, **_rest_arms("l", "r")).hold(6)
    return k.render(), k.num_frames


def hop(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    stand = _PREFIX[p.side or "left"]
    free = "r" if stand == "l" else "l"
    k = Keys().hold(6).to(12, **_lr(free, hip_flex=30 * D, knee=85 * D), **_both(sh_abd=30 * D))
    for _ in range(p.reps):
        k.to(st.dur(5, p), **_lr(stand, knee=28 * D, hip_flex=18 * D, ankle=-18 * D))
        k.to(st.dur(4, p), **_lr(stand, knee=0.05, hip_flex=0.0, ankle=20 * D), lift=0.02)
        k.to(st.dur(4, p), lift=0.08, plant=0.0)
        k.to(st.dur(4, p), lift=0.0, **_lr(stand, ankle=0.0))
        k.to(1, plant=1.0)
        k.to(st.dur(4, p), **_lr(stand, knee=22 * D, hip_flex=12 * D))
    k.to(12, **_lr(free, hip_flex=0.0, knee=0.05), **_lr(stand, knee=0.05, hip_flex=0.0), **_both(sh_abd=0.2))
    k.hold(6)
    return k.render(), k.num_frames


def stretch(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    k = Keys().hold(6)
    up = _both(sh_abd=170 * D, elbow=0.08, spread=0.5, grip=0.0, wrist=-20 * D)
    k.pose(st.dur(20, p), up)
    if p.direction == "up":
        k.to(st.dur(10, p), spine_bend=-10 * D, neck_nod=-20 * D, **_both(ankle=22 * D))
    else:
        sign = 1.0 if p.direction == "left" else -1.0
        k.to(st.dur(14, p), spine_side=sign * 26 * D * st.size, root_roll=sign * 6 * D, neck_tilt=sign * 10 * D)
    k.hold(st.dur(22, p))
    k.pose(
        st.dur(14, p),
        {
            "spine_bend": 0.03,
            "neck_nod": 0.05,
            "spine_side": 0.0,
            "root_roll": 0.0,
            "neck_tilt": 0.0,
            **_both(ankle=0.0),
        },
    )
    k.pose(st.dur(16, p), _rest_arms("l", "r"))
    k.hold(6)
    return k.render(), k.num_frames


def kick(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    s = _PREFIX[p.side or "right"]
    o = "l" if s == "r" else "r"
    a = min(st.amp(p), 1.25)
    k = Keys().hold(6).to(10, **_both(elbow=80 * D, sh_flex=30 * D, sh_abd=25 * D, grip=0.7), **_lr(o, knee=12 * D))
    for _ in range(p.reps):
        k.to(st.dur(8, p), **_lr(s, hip_flex=45 * D * a, knee=80 * D))
        k.to(5, **_lr(s, hip_flex=72 * D * a, knee=6 * D, ankle=20 * D), **_lr(o, sh_flex=55 * D), spine_bend=-8 * D)
        k.to(6, **_lr(s, hip_flex=40 * D * a, knee=75 * D), **_lr(o, sh_flex=30 * D), spine_bend=0.03)
        k.to(st.dur(8, p), **_lr(s, hip_flex=0.0, knee=0.05, ankle=0.0))
        k.hold(5)
    k.pose(12, _rest_arms("l", "r") | _REST_LEGS).hold(6)
    return k.render(), k.num_frames


# ------------------------------------------------------------------------------------------------ arms
def wave(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    arms = _sides(p)
    raised: dict[str, float] = {}
    for s in arms:
        raised |= _lr(s, sh_abd=85 * D, sh_flex=15 * D, sh_twist=80 * D, elbow=80 * D, grip=0.0, spread=0.7)
    k = Keys().hold(6).pose(st.dur(14, p), raised)
    half = st.dur(7, p)
    for _ in range(p.reps):
        k.to(half, **{f"{s}_elbow": 55 * D for s in arms}, **{f"{s}_wrist": -15 * D for s in arms})
        k.to(half, **{f"{s}_elbow": 105 * D for s in arms}, **{f"{s}_wrist": 15 * D for s in arms})
    k.to(half, **{f"{s}_elbow": 80 * D for s in arms}, **{f"{s}_wrist": 0.0 for s in arms})
    k.pose(st.dur(14, p), _rest_arms(*arms))
    k.hold(6)
    tracks = k.render()
    return add(tracks, k.num_frames, expr_0=0.6 * envelope(k.num_frames, 6, k.num_frames - 6, 10)), k.num_frames


def clap(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    k = (
        Keys()
        .hold(6)
        .to(12, **_both(sh_flex=55 * D, sh_horiz=22 * D, sh_twist=45 * D, elbow=70 * D, grip=0.05, spread=0.2))
    )
    half = st.dur(6, p)
    for _ in range(p.reps):
        k.to(half, **_both(sh_horiz=48 * D, elbow=62 * D))
        k.to(half, **_both(sh_horiz=22 * D, elbow=70 * D))
    k.pose(12, _rest_arms("l", "r"))
    k.hold(6)
    tracks = k.render()
    return add(tracks, k.num_frames, expr_0=0.5 * envelope(k.num_frames, 6, k.num_frames - 6, 10)), k.num_frames


def raise_arms(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    arms = _sides(p)
    pose: dict[str, float] = {}
    for s in arms:
        if p.direction == "forward":
            pose |= _lr(s, sh_flex=90 * D, sh_abd=10 * D, elbow=0.05, grip=0.1)
        else:
            pose |= _lr(s, sh_abd=165 * D, sh_flex=10 * D, elbow=0.08, grip=0.1)
    k = Keys().hold(6).pose(st.dur(20, p), pose).hold(st.dur(20, p)).pose(st.dur(20, p), _rest_arms(*arms)).hold(6)
    return k.render(), k.num_frames


def point(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    s = _PREFIX[p.side or "right"]
    outward = {"l": "left", "r": "right"}[s]
    d = p.direction or "forward"
    if d == "forward":
        arm = _lr(s, sh_flex=85 * D, sh_abd=12 * D, elbow=0.05)
        look = 0.0
    elif d == "up":
        arm = _lr(s, sh_flex=150 * D, sh_abd=25 * D, elbow=0.05)
        look = 0.0
    elif d == outward:
        arm = _lr(s, sh_abd=88 * D, sh_flex=10 * D, elbow=0.05)
        look = 1.0
    else:  # across the body
        arm = _lr(s, sh_flex=80 * D, sh_horiz=55 * D, sh_abd=15 * D, elbow=0.1)
        look = -1.0
    side_sign = 1.0 if s == "l" else -1.0
    head = {
        "neck_shake": side_sign * look * 35 * D,
        "spine_twist": side_sign * look * 10 * D,
        "neck_nod": -15 * D if d == "up" else 0.05,
    }
    k = Keys().hold(6).to(st.dur(14, p), **arm, **_lr(s, point=1.0), **head)
    k.hold(st.dur(30, p))
    k.to(st.dur(14, p), **_rest_arms(s), neck_shake=0.0, spine_twist=0.0, neck_nod=0.05).hold(6)
    return k.render(), k.num_frames


def punch(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    guard = _both(sh_flex=45 * D, sh_abd=20 * D, sh_horiz=30 * D, elbow=118 * D, grip=1.0) | _both(knee=14 * D)
    k = Keys().hold(4).pose(12, guard)
    order = ["l", "r"] * p.reps if p.side == "both" else [_PREFIX[p.side or "right"]] * p.reps
    for s in order[: max(p.reps, 2) if p.side == "both" else p.reps]:
        sign = -1.0 if s == "l" else 1.0
        k.to(
            max(st.dur(7, p), 6.0),
            **_lr(s, sh_flex=88 * D, sh_horiz=10 * D, sh_abd=8 * D, elbow=0.08),
            spine_twist=sign * 20 * D,
        )
        k.to(
            max(st.dur(9, p), 7.0),
            **_lr(s, sh_flex=45 * D, sh_horiz=30 * D, sh_abd=20 * D, elbow=118 * D),
            spine_twist=0.0,
        )
        k.hold(st.dur(3, p))
    k.pose(12, _rest_arms("l", "r") | _both(knee=0.05)).hold(6)
    return k.render(), k.num_frames


def throw(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    s = _PREFIX[p.side or "right"]
    o = "l" if s == "r" else "r"
    sign = 1.0 if s == "l" else -1.0  # spine twist towards the throwing arm's side winds up
    k = Keys().hold(6)
    for _ in range(p.reps):
        k.to(
            st.dur(16, p),
            **_lr(s, sh_abd=100 * D, sh_twist=80 * D, elbow=90 * D, grip=0.8),
            **_lr(o, sh_flex=50 * D, elbow=30 * D),
            spine_twist=sign * 25 * D,
            spine_bend=-5 * D,
        )
        k.to(
            6,
            **_lr(s, sh_flex=110 * D, sh_abd=60 * D, sh_twist=0.0, elbow=15 * D, grip=0.1),
            **_lr(o, hip_flex=25 * D, knee=15 * D, sh_flex=0.05),
            spine_twist=-sign * 30 * D,
            spine_bend=18 * D,
        )
        k.to(6, **_lr(s, sh_flex=40 * D, sh_horiz=40 * D, sh_abd=20 * D), spine_bend=25 * D)
        k.pose(st.dur(18, p), _rest_arms("l", "r") | _REST_LEGS | {"spine_twist": 0.0, "spine_bend": 0.03})
        k.hold(4)
    k.hold(4)
    return k.render(), k.num_frames


def arm_circles(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    arms = _sides(p)
    period = st.dur(16, p)
    lead = 14
    k = Keys().hold(4).pose(10, {f"{s}_{c}": v for s in arms for c, v in (("sh_abd", 85 * D), ("elbow", 0.05))})
    k.hold(p.reps * period)
    k.pose(12, _rest_arms(*arms)).hold(6)
    n = k.num_frames
    tracks = k.render()
    sign = 1.0 if p.direction != "backward" else -1.0
    env = envelope(n, lead - 2, lead + p.reps * period + 2, period * 0.4)
    ph = sign * phase(n, lead, period)
    for s in arms:
        tracks[f"{s}_sh_flex"] = tracks.get(f"{s}_sh_flex", np.full(n, 0.05)) + env * 22 * D * st.size * np.sin(ph)
        tracks[f"{s}_sh_abd"] = tracks[f"{s}_sh_abd"] + env * 22 * D * st.size * (np.cos(ph) - 1.0) / 2.0
    return tracks, n


# ------------------------------------------------------------------------------------------------ head
def nod(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    k = Keys().hold(10)
    for _ in range(p.reps):
        k.to(st.dur(8, p), neck_nod=30 * D * st.size, spine_bend=5 * D).to(st.dur(8, p), neck_nod=-4 * D)
    k.to(st.dur(8, p), neck_nod=0.05, spine_bend=0.03).hold(12)
    return k.render(), k.num_frames


def shake_head(p: ActionParams, st: _Style) -> tuple[Tracks, int]:
    k = Keys().hold(10)
    for _ in range(p.reps):
        k.to(st.dur(8, p), neck_shake=38 * D * st.size).to(st.dur(8, p), neck_shake=-38 * D * st.size)
    k.to(st.dur(8, p), neck_shake=0.0).hold(12)
    return k.render(), k.num_frames


_SPECS: tuple[ActionSpec, ...] = (
    ActionSpec(
        "walk",
        walk,
        directions=("forward", "backward", "circle_left", "circle_right"),
        direction_weights=(3.0, 1.0, 1.0, 1.0),  # most walks in real captions go forward
        reps=(2, 4),
        speeds=("slow", "normal", "fast"),
    ),
    ActionSpec("run", run, reps=(2, 5), speeds=("normal", "fast")),
    ActionSpec("turn", turn, sides=("left", "right"), directions=("quarter", "around"), speeds=("slow", "normal")),
    ActionSpec("spin", spin, sides=("left", "right"), speeds=("slow", "normal", "fast")),
    ActionSpec("jump", jump, directions=("in_place", "forward"), reps=(1, 3), amplitudes=("small", "normal", "large")),
    ActionSpec("squat", squat, reps=(1, 3), speeds=("slow", "normal", "fast"), amplitudes=("small", "normal", "large")),
    ActionSpec("kick", kick, sides=("left", "right"), reps=(1, 3), amplitudes=("small", "normal", "large")),
    ActionSpec("punch", punch, sides=("left", "right", "both"), reps=(2, 4), speeds=("normal", "fast")),
    ActionSpec("wave", wave, sides=("left", "right", "both"), reps=(2, 5), speeds=("slow", "normal", "fast")),
    ActionSpec("clap", clap, reps=(3, 7), speeds=("slow", "normal", "fast")),
    ActionSpec(
        "raise_arms",
        raise_arms,
        sides=("left", "right", "both"),
        directions=("up", "forward"),
        speeds=("slow", "normal"),
    ),
    ActionSpec("bow", bow, reps=(1, 2), amplitudes=("small", "normal", "large"), speeds=("slow", "normal")),
    ActionSpec("sit_down", sit_down, speeds=("slow", "normal", "fast"), end="sit"),
    ActionSpec("stand_up", stand_up, speeds=("slow", "normal", "fast"), start="sit"),
    ActionSpec("side_step", side_step, sides=("left", "right"), reps=(2, 4), speeds=("slow", "normal", "fast")),
    ActionSpec("stretch", stretch, directions=("up", "left", "right")),
    ActionSpec("point", point, sides=("left", "right"), directions=("forward", "left", "right", "up")),
    ActionSpec("crouch_walk", crouch_walk, reps=(2, 3), speeds=("slow", "normal")),
    ActionSpec("jumping_jacks", jumping_jacks, reps=(2, 5), speeds=("normal", "fast")),
    ActionSpec("lunge", lunge, sides=("left", "right"), reps=(1, 3), speeds=("slow", "normal")),
    ActionSpec("nod", nod, reps=(2, 4), speeds=("slow", "normal", "fast")),
    ActionSpec("shake_head", shake_head, reps=(2, 4), speeds=("slow", "normal", "fast")),
    ActionSpec("march", march, reps=(2, 4), speeds=("slow", "normal", "fast")),
    ActionSpec("throw", throw, sides=("left", "right"), reps=(1, 2)),
    ActionSpec("hop", hop, sides=("left", "right"), reps=(2, 4), speeds=("normal", "fast")),
    ActionSpec(
        "arm_circles",
        arm_circles,
        sides=("left", "right", "both"),
        directions=("forward", "backward"),
        reps=(2, 5),
        speeds=("normal", "fast"),
    ),
)

#: The vocabulary, by name.
ACTIONS: Mapping[str, ActionSpec] = MappingProxyType({spec.name: spec for spec in _SPECS})
ACTION_NAMES: tuple[str, ...] = tuple(ACTIONS)


@dataclass(frozen=True)
class Step:
    """One action of a clip and how it is performed."""

    action: str
    params: ActionParams

    def as_dict(self) -> dict[str, object]:
        return {"action": self.action, **self.params.as_dict()}


@dataclass(frozen=True)
class Clip:
    """A generated text-to-motion clip: its actions and channel tracks."""

    steps: tuple[Step, ...]
    tracks: Tracks
    num_frames: int


def followers(action: str) -> tuple[str, ...]:
    """Actions that can follow ``action`` in a two-action clip (they start in the state it ends in)."""
    end = ACTIONS[action].end
    return tuple(name for name, spec in ACTIONS.items() if spec.start == end and name != action)


def _render(steps: Sequence[Step], style: _Style) -> tuple[Tracks, int]:
    tracks: Tracks | None = None
    n = 0
    for step in steps:
        t, m = ACTIONS[step.action].generate(step.params, style)
        tracks, n = (t, m) if tracks is None else concat(tracks, n, t, m)
    assert tracks is not None
    return tracks, n


def _fit(steps: list[Step], style: _Style) -> tuple[list[Step], Tracks, int]:
    """Fewer repetitions, then a single action, until the clip is at most MAX_FRAMES long."""
    tracks, n = _render(steps, style)
    while n > MAX_FRAMES:
        longest = max(range(len(steps)), key=lambda i: steps[i].params.reps - ACTIONS[steps[i].action].reps[0])
        spec = ACTIONS[steps[longest].action]
        if steps[longest].params.reps > spec.reps[0]:
            p = steps[longest].params
            steps[longest] = Step(steps[longest].action, replace(p, reps=p.reps - 1))
        elif any(s.params.speed == "slow" for s in steps):
            steps = [
                Step(s.action, replace(s.params, speed="normal") if s.params.speed == "slow" else s.params)
                for s in steps
            ]
        elif len(steps) > 1:
            steps = steps[:1]
        else:
            style.tempo = min(style.tempo, 1.0) * 0.9
        tracks, n = _render(steps, style)
    return steps, tracks, n


def make_clip(rng: np.random.Generator, action: str, *, second: str | None = None) -> Clip:
    """A clip of ``action`` (then ``second`` when given) with random parameters, 40-196 frames long."""
    style = _Style(rng, tempo=float(rng.uniform(0.92, 1.08)), size=float(rng.uniform(0.9, 1.1)))
    steps = [Step(action, ACTIONS[action].sample(rng))]
    if second is not None:
        steps.append(Step(second, ACTIONS[second].sample(rng)))
    fitted, tracks, n = _fit(steps, style)
    if n < MIN_FRAMES:  # hold the final pose a little longer
        pad = MIN_FRAMES - n
        tracks = {k: np.concatenate([v, np.full(pad, v[-1])]) for k, v in tracks.items()}
        n = MIN_FRAMES
    _idle(tracks, n, rng)
    return Clip(tuple(fitted), tracks, n)


def _idle(tracks: Tracks, n: int, rng: np.random.Generator) -> None:
    """Breathing, small head, finger and face wander, so that equal parameters never give identical clips."""
    add(
        tracks,
        n,
        spine_bend=1.2 * D * smooth_noise(n, rng, 110.0),
        neck_nod=2.0 * D * smooth_noise(n, rng, 80.0),
        neck_shake=3.0 * D * smooth_noise(n, rng, 120.0),
        l_grip=0.06 * smooth_noise(n, rng, 60.0),
        r_grip=0.06 * smooth_noise(n, rng, 60.0),
        **{f"expr_{i}": 0.25 * smooth_noise(n, rng, 70.0) + rng.normal(0.0, 0.3) for i in range(5)},
    )
