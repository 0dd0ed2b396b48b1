"""Dances to the synthetic music: each genre has its own set of moves, and every move hits its poses on beats.

A move is a short cycle of key poses, one per beat; a dance picks a move per bar (sometimes mirrored) and
keys the pose of every beat at the beat's exact time. Between beats the body moves with a smoothstep, so
joint speed falls to zero on each beat (a kinematic beat) and peaks between beats; the downbeat of each bar
is accented. Turns are quarter turns hit on the beats, and steps travel through foot locking.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType

import numpy as np

from motioncraft.data.synth.audio import GENRES, Score
from motioncraft.data.synth.body import Tracks
from motioncraft.data.synth.tracks import CHANNELS, Keys
from motioncraft.motion.layout import FPS

D = math.pi / 180.0
#: Channels holding plain numbers rather than angles (everything else in a pose is written in degrees).
_LINEAR = frozenset(
    {"l_grip", "r_grip", "l_point", "r_point", "l_spread", "r_spread", "side", "fwd", "lift", "plant"}
    | {f"expr_{i}" for i in range(5)}
)
# channels whose sign flips in a mirrored move (besides swapping left and right)
_ODD = frozenset({"spine_side", "spine_twist", "neck_shake", "neck_tilt", "root_roll", "side", "turn"})

Pose = Mapping[str, float]


def _pose(**values: float) -> dict[str, float]:
    return {k: (v if k in _LINEAR or k == "turn" else v * D) for k, v in values.items()}


#: The stance every dance pose starts from: knees soft, arms ready.
BASE: Mapping[str, float] = MappingProxyType(
    _pose(
        l_knee=10,
        r_knee=10,
        l_hip_flex=5,
        r_hip_flex=5,
        l_hip_abd=4,
        r_hip_abd=4,
        l_ankle=-4,
        r_ankle=-4,
        l_sh_abd=20,
        r_sh_abd=20,
        l_sh_flex=10,
        r_sh_flex=10,
        l_sh_horiz=0,
        r_sh_horiz=0,
        l_sh_twist=0,
        r_sh_twist=0,
        l_elbow=35,
        r_elbow=35,
        l_wrist=0,
        r_wrist=0,
        l_collar=0,
        r_collar=0,
        l_hip_rot=0,
        r_hip_rot=0,
        spine_bend=3,
        spine_side=0,
        spine_twist=0,
        neck_nod=3,
        neck_shake=0,
        neck_tilt=0,
        root_roll=0,
        root_pitch=0,
        l_point=0,
        r_point=0,
    )
)

# moves: one pose per beat (degrees, "turn" = quarter turns to the left). Written for the left lead.
_MOVES: Mapping[str, tuple[Pose, ...]] = MappingProxyType(
    {
        "bounce": (
            _pose(
                l_knee=32,
                r_knee=32,
                l_hip_flex=22,
                r_hip_flex=22,
                l_ankle=-16,
                r_ankle=-16,
                spine_bend=14,
                l_elbow=75,
                r_elbow=75,
                l_sh_flex=30,
                r_sh_flex=30,
            ),
            _pose(l_knee=6, r_knee=6, l_hip_flex=3, r_hip_flex=3, spine_bend=0, l_elbow=40, r_elbow=40, neck_nod=-6),
        ),
        "step_touch": (
            _pose(l_hip_abd=16, r_hip_abd=3, r_knee=24, r_hip_flex=10, spine_side=6, l_sh_abd=50, l_elbow=60),
            _pose(l_hip_abd=3, r_hip_abd=3, l_knee=18, r_knee=18, l_hip_flex=10, r_hip_flex=10, spine_bend=8),
            _pose(r_hip_abd=16, l_hip_abd=3, l_knee=24, l_hip_flex=10, spine_side=-6, r_sh_abd=50, r_elbow=60),
            _pose(l_hip_abd=3, r_hip_abd=3, l_knee=18, r_knee=18, l_hip_flex=10, r_hip_flex=10, spine_bend=8),
        ),
        "arm_pump": (
            _pose(
                l_sh_flex=165,
                l_sh_abd=15,
                l_elbow=15,
                r_sh_flex=20,
                r_elbow=95,
                l_grip=1,
                r_grip=1,
                l_knee=22,
                r_knee=22,
                neck_nod=-8,
            ),
            _pose(
                r_sh_flex=165,
                r_sh_abd=15,
                r_elbow=15,
                l_sh_flex=20,
                l_elbow=95,
                l_grip=1,
                r_grip=1,
                l_knee=6,
                r_knee=6,
                neck_nod=6,
            ),
        ),
        "shoulder_shimmy": (
            _pose(
                l_collar=18,
                r_collar=-4,
                spine_twist=12,
                l_elbow=80,
                r_elbow=80,
                l_sh_flex=25,
                r_sh_flex=25,
                l_knee=20,
                r_knee=14,
            ),
            _pose(
                r_collar=18,
                l_collar=-4,
                spine_twist=-12,
                l_elbow=80,
                r_elbow=80,
                l_sh_flex=25,
                r_sh_flex=25,
                r_knee=20,
                l_knee=14,
            ),
        ),
        "hip_sway": (
            _pose(
                root_roll=9, spine_side=-12, l_hip_abd=12, r_knee=22, l_sh_abd=40, r_sh_abd=25, l_elbow=70, neck_tilt=5
            ),
            _pose(
                root_roll=-9, spine_side=12, r_hip_abd=12, l_knee=22, r_sh_abd=40, l_sh_abd=25, r_elbow=70, neck_tilt=-5
            ),
        ),
        "spin": tuple(
            _pose(
                turn=1,
                l_sh_abd=75,
                r_sh_abd=75,
                l_elbow=15,
                r_elbow=15,
                l_knee=k,
                r_knee=20 - k + 6,
                l_spread=0.6,
                r_spread=0.6,
            )
            for k in (20, 8, 20, 8)
        ),
        "clap_step": (
            _pose(
                l_sh_flex=55,
                r_sh_flex=55,
                l_sh_horiz=48,
                r_sh_horiz=48,
                l_sh_twist=45,
                r_sh_twist=45,
                l_elbow=62,
                r_elbow=62,
                l_knee=24,
                r_knee=24,
                l_hip_flex=14,
                r_hip_flex=14,
                l_grip=0.05,
                r_grip=0.05,
            ),
            _pose(
                l_sh_flex=40,
                r_sh_flex=40,
                l_sh_horiz=15,
                r_sh_horiz=15,
                l_sh_twist=45,
                r_sh_twist=45,
                l_elbow=75,
                r_elbow=75,
                l_knee=6,
                r_knee=6,
                l_grip=0.05,
                r_grip=0.05,
            ),
        ),
        "point_up": (
            _pose(
                l_sh_flex=150,
                l_sh_abd=25,
                l_elbow=5,
                l_point=1,
                r_sh_abd=30,
                r_elbow=80,
                neck_nod=-12,
                neck_shake=10,
                r_knee=22,
            ),
            _pose(
                r_sh_flex=150,
                r_sh_abd=25,
                r_elbow=5,
                r_point=1,
                l_sh_abd=30,
                l_elbow=80,
                neck_nod=-12,
                neck_shake=-10,
                l_knee=22,
            ),
        ),
        "body_roll": (
            _pose(spine_bend=18, neck_nod=14, l_knee=28, r_knee=28, l_hip_flex=20, r_hip_flex=20),
            _pose(spine_bend=4, neck_nod=-4, l_knee=16, r_knee=16, l_hip_flex=10, r_hip_flex=10),
            _pose(spine_bend=-10, neck_nod=-12, l_knee=6, r_knee=6, root_pitch=-4, l_sh_abd=35, r_sh_abd=35),
            _pose(spine_bend=6, neck_nod=4, l_knee=16, r_knee=16, l_hip_flex=10, r_hip_flex=10),
        ),
        "shuffle": (
            _pose(
                l_hip_flex=40, l_knee=60, r_knee=18, r_hip_flex=-8, l_sh_flex=-20, r_sh_flex=40, l_elbow=80, r_elbow=80
            ),
            _pose(
                r_hip_flex=40, r_knee=60, l_knee=18, l_hip_flex=-8, r_sh_flex=-20, l_sh_flex=40, l_elbow=80, r_elbow=80
            ),
        ),
        "kick_step": (
            _pose(
                r_hip_flex=55,
                r_knee=8,
                r_ankle=20,
                l_knee=18,
                spine_bend=-6,
                l_sh_flex=50,
                r_sh_flex=-15,
                l_elbow=90,
                r_elbow=90,
                l_grip=0.9,
                r_grip=0.9,
            ),
            _pose(
                r_hip_flex=8,
                r_knee=18,
                l_knee=18,
                spine_bend=8,
                l_sh_flex=20,
                r_sh_flex=20,
                l_elbow=90,
                r_elbow=90,
                l_grip=0.9,
                r_grip=0.9,
            ),
        ),
        "toprock": (
            _pose(
                r_hip_flex=30,
                r_hip_rot=25,
                r_knee=30,
                l_knee=16,
                spine_twist=-16,
                l_sh_flex=60,
                l_sh_horiz=40,
                l_elbow=70,
                r_sh_abd=50,
                r_elbow=60,
                l_grip=0.8,
                r_grip=0.8,
            ),
            _pose(
                l_knee=14,
                r_knee=14,
                spine_twist=0,
                l_sh_abd=40,
                r_sh_abd=40,
                l_elbow=70,
                r_elbow=70,
                l_grip=0.8,
                r_grip=0.8,
                neck_nod=8,
            ),
            _pose(
                l_hip_flex=30,
                l_hip_rot=25,
                l_knee=30,
                r_knee=16,
                spine_twist=16,
                r_sh_flex=60,
                r_sh_horiz=40,
                r_elbow=70,
                l_sh_abd=50,
                l_elbow=60,
                l_grip=0.8,
                r_grip=0.8,
            ),
            _pose(
                l_knee=14,
                r_knee=14,
                spine_twist=0,
                l_sh_abd=40,
                r_sh_abd=40,
                l_elbow=70,
                r_elbow=70,
                l_grip=0.8,
                r_grip=0.8,
                neck_nod=8,
            ),
        ),
        "arm_wave": (
            _pose(
                l_sh_abd=110,
                l_elbow=10,
                l_wrist=-20,
                r_sh_abd=70,
                r_elbow=45,
                r_wrist=20,
                spine_side=8,
                l_spread=0.7,
                r_spread=0.7,
                l_grip=0.0,
                r_grip=0.0,
            ),
            _pose(
                l_sh_abd=85,
                l_elbow=35,
                l_wrist=15,
                r_sh_abd=95,
                r_elbow=15,
                r_wrist=-15,
                spine_side=0,
                l_spread=0.7,
                r_spread=0.7,
                l_grip=0.0,
                r_grip=0.0,
            ),
            _pose(
                l_sh_abd=70,
                l_elbow=45,
                l_wrist=20,
                r_sh_abd=110,
                r_elbow=10,
                r_wrist=-20,
                spine_side=-8,
                l_spread=0.7,
                r_spread=0.7,
                l_grip=0.0,
                r_grip=0.0,
            ),
            _pose(
                l_sh_abd=95,
                l_elbow=15,
                l_wrist=-15,
                r_sh_abd=85,
                r_elbow=35,
                r_wrist=15,
                spine_side=0,
                l_spread=0.7,
                r_spread=0.7,
                l_grip=0.0,
                r_grip=0.0,
            ),
        ),
        "flow": (
            _pose(
                l_sh_flex=120,
                l_sh_abd=40,
                l_elbow=30,
                l_wrist=-25,
                r_sh_abd=30,
                r_elbow=50,
                l_knee=8,
                r_knee=24,
                neck_shake=15,
                l_spread=0.5,
            ),
            _pose(
                l_sh_flex=60,
                l_sh_abd=60,
                l_elbow=20,
                r_sh_flex=60,
                r_sh_abd=60,
                r_elbow=20,
                l_knee=16,
                r_knee=16,
                l_spread=0.5,
                r_spread=0.5,
            ),
            _pose(
                r_sh_flex=120,
                r_sh_abd=40,
                r_elbow=30,
                r_wrist=-25,
                l_sh_abd=30,
                l_elbow=50,
                r_knee=8,
                l_knee=24,
                neck_shake=-15,
                r_spread=0.5,
            ),
            _pose(
                l_sh_flex=60,
                l_sh_abd=60,
                l_elbow=20,
                r_sh_flex=60,
                r_sh_abd=60,
                r_elbow=20,
                l_knee=16,
                r_knee=16,
                l_spread=0.5,
                r_spread=0.5,
            ),
        ),
    }
)

#: Per genre: its moves, its dance styles (for the pseudo-captions) and how the hands and face look.
MOVE_SETS: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {
        "street": ("bounce", "arm_pump", "shoulder_shimmy", "step_touch"),
        "house": ("shuffle", "step_touch", "body_roll", "clap_step"),
        "latin": ("hip_sway", "spin", "step_touch", "arm_wave"),
        "pop": ("point_up", "clap_step", "body_roll", "hip_sway"),
        "folk": ("flow", "arm_wave", "spin", "step_touch"),
        "electro": ("toprock", "kick_step", "arm_pump", "spin"),
    }
)
STYLES: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {
        "street": ("hip-hop", "popping", "locking"),
        "house": ("house", "shuffle"),
        "latin": ("salsa", "cha-cha", "reggaeton"),
        "pop": ("k-pop", "jazz-funk"),
        "folk": ("dai", "korean", "chinese classical"),
        "electro": ("breaking", "krump"),
    }
)
_HANDS: Mapping[str, Pose] = MappingProxyType(
    {
        "street": {"l_grip": 0.7, "r_grip": 0.7},
        "house": {"l_grip": 0.4, "r_grip": 0.4},
        "latin": {"l_grip": 0.15, "r_grip": 0.15, "l_spread": 0.4, "r_spread": 0.4},
        "pop": {"l_grip": 0.3, "r_grip": 0.3},
        "folk": {"l_grip": 0.05, "r_grip": 0.05, "l_spread": 0.3, "r_spread": 0.3},
        "electro": {"l_grip": 0.9, "r_grip": 0.9},
    }
)
if set(MOVE_SETS) != set(GENRES) or set(STYLES) != set(GENRES):  # pragma: no cover - a programming error
    raise RuntimeError("every music genre needs a move set and styles")

_SONG_A = (
    "midnight",
    "golden",
    "electric",
    "silver",
    "neon",
    "wild",
    "summer",
    "crimson",
    "velvet",
    "paper",
    "broken",
    "endless",
    "hidden",
    "lonely",
    "burning",
    "frozen",
)
_SONG_B = (
    "river",
    "city",
    "heart",
    "horizon",
    "fire",
    "dream",
    "highway",
    "garden",
    "echo",
    "storm",
    "mirror",
    "parade",
    "signal",
    "harbor",
    "lantern",
    "rhythm",
)


def song_title(rng: np.random.Generator) -> str:
    """A made-up song title ("neon harbor")."""
    return f"{_SONG_A[int(rng.integers(len(_SONG_A)))]} {_SONG_B[int(rng.integers(len(_SONG_B)))]}"


def _mirror(pose: Pose) -> dict[str, float]:
    out: dict[str, float] = {}
    for k, v in pose.items():
        name = {"l_": "r_", "r_": "l_"}.get(k[:2], k[:2]) + k[2:] if k[:2] in ("l_", "r_") else k
        out[name] = -v if k in _ODD else v
    return out


def dance_tracks(score: Score, rng: np.random.Generator, num_frames: int) -> tuple[Tracks, list[str]]:
    """Channel tracks of a dance to ``score`` and the names of the moves danced (one per bar)."""
    beats = score.beats * FPS  # beat times in frames
    moves = MOVE_SETS[score.genre]
    size = float(rng.uniform(0.85, 1.15))
    hands = dict(_HANDS[score.genre])
    base = {**BASE, **hands, "expr_0": float(rng.uniform(0.2, 0.8)), "expr_1": float(rng.uniform(-0.3, 0.3))}
    keys = Keys(base)
    yaw = 0.0
    danced: list[str] = []
    previous = ""
    for bar_start in range(0, len(beats), 4):  # over bars and beats (tens), never over frames
        choices = [m for m in moves if m != previous] if rng.random() < 0.7 else list(moves)
        move = str(rng.choice(choices))
        previous = move
        mirrored = bool(rng.random() < 0.5)
        danced.append(move)
        cycle = _MOVES[move]
        for k in range(4):
            b = bar_start + k
            if b >= len(beats):
                break
            pose = dict(cycle[k % len(cycle)])
            if mirrored:
                pose = _mirror(pose)
            accent = 1.25 if k == 0 else 1.0
            target = dict(base)
            for name, v in pose.items():
                if name == "turn":
                    continue
                rest = base.get(name, CHANNELS[name])
                target[name] = rest + (v - rest) * (size * accent if name not in _LINEAR else 1.0)
            yaw += pose.get("turn", 0.0) * math.pi / 2
            target["yaw"] = yaw
            for side, sign in (("l", 1.0), ("r", -1.0)):  # hands flex with the beat unless the move sets them
                if f"{side}_grip" not in pose:
                    target[f"{side}_grip"] = float(np.clip(base[f"{side}_grip"] + 0.15 * sign * (-1.0) ** b, 0, 1))
            # the face moves with the music too: brighter on the downbeat, brows alternating on the beats
            target["expr_0"] = base["expr_0"] + (0.3 if k == 0 else 0.0)
            target["expr_1"] = base["expr_1"] + (0.25 if k == 2 else 0.0)
            target["expr_2"] = 0.25 * (-1.0) ** b
            target["expr_3"] = float(rng.normal(0.0, 0.2))
            target["expr_4"] = 0.3 if k == 0 else 0.0
            keys.pose(beats[b] - keys.time, target)
    keys.hold(max(num_frames - 1 - keys.time, 0.0))
    return keys.render(num_frames), danced


def settle_on_beats(frames: np.ndarray, score: Score) -> np.ndarray:
    """Re-time the horizontal root travel so that it, too, starts and stops on the beats (in place).

    Foot locking moves the pelvis whenever the supporting foot changes, which can happen between beats; keeping
    the travel of every beat but easing it in and out between the beats keeps the kinematic beats on the music.
    """
    from motioncraft.data.synth.tracks import keyed
    from motioncraft.motion.layout import SLICES

    keys = np.concatenate([[0.0], score.beats * FPS, [len(frames) - 1.0]])
    keys = np.unique(np.clip(keys, 0.0, len(frames) - 1.0))
    t = np.arange(len(frames), dtype=np.float64)
    trans = SLICES["trans"]
    for axis in (trans.start, trans.start + 2):
        frames[:, axis] = keyed(len(frames), keys, np.interp(keys, t, frames[:, axis]))
    return frames
