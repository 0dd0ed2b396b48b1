"""The SMPL-X 55-joint kinematic tree (names, parents, mirror map, named joint groups).

Order and names follow SMPL-X (docs/design.md §2): body 0..21, jaw 22, eyes 23-24, left-hand fingers
25..39 and right-hand fingers 40..54, each hand ordered index, middle, pinky, ring, thumb (1..3 from
the knuckle out). SMPL-X's own names for the eyes are ``left_eye_smplhf``/``right_eye_smplhf``;
we use ``left_eye``/``right_eye``. Left is the subject's left, i.e. +x in the SMPL-X rest frame.
"""

from __future__ import annotations

from types import MappingProxyType

_BODY_NAMES = (
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "jaw",
    "left_eye",
    "right_eye",
)
FINGERS: tuple[str, ...] = ("index", "middle", "pinky", "ring", "thumb")
_HAND_NAMES = tuple(f"{side}_{finger}{k}" for side in ("left", "right") for finger in FINGERS for k in (1, 2, 3))

#: The 55 SMPL-X joint names in model order.
JOINT_NAMES: tuple[str, ...] = _BODY_NAMES + _HAND_NAMES
NUM_JOINTS = len(JOINT_NAMES)
JOINT_INDEX: MappingProxyType[str, int] = MappingProxyType({n: i for i, n in enumerate(JOINT_NAMES)})

_BODY_PARENTS = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 15, 15, 15)


def _hand_parents(wrist: int, first: int) -> tuple[int, ...]:
    # each finger is a chain of three joints hanging off the wrist
    out: list[int] = []
    for f in range(len(FINGERS)):
        base = first + 3 * f
        out += [wrist, base, base + 1]
    return tuple(out)


#: Parent of every joint (-1 for the root); parents always precede their children.
PARENTS: tuple[int, ...] = _BODY_PARENTS + _hand_parents(20, 25) + _hand_parents(21, 40)


def _mirror_name(name: str) -> str:
    for a, b in (("left_", "right_"), ("right_", "left_")):
        if name.startswith(a):
            return b + name[len(a) :]
    return name


#: ``LEFT_RIGHT[j]`` is the joint mirroring ``j`` (itself for midline joints).
LEFT_RIGHT: tuple[int, ...] = tuple(JOINT_INDEX[_mirror_name(n)] for n in JOINT_NAMES)


def _depths(parents: tuple[int, ...]) -> tuple[int, ...]:
    depth: list[int] = []
    for p in parents:
        depth.append(0 if p < 0 else depth[p] + 1)
    return tuple(depth)


#: Distance of each joint from the root; joints of equal depth can be posed in parallel.
DEPTH: tuple[int, ...] = _depths(PARENTS)
#: Joints grouped by depth, root level first (what batched forward kinematics iterates over).
DEPTH_LEVELS: tuple[tuple[int, ...], ...] = tuple(
    tuple(j for j, d in enumerate(DEPTH) if d == level) for level in range(max(DEPTH) + 1)
)
#: ``(child, parent)`` pairs, one per bone, for drawing skeletons.
BONES: tuple[tuple[int, int], ...] = tuple((j, p) for j, p in enumerate(PARENTS) if p >= 0)


def _idx(*names: str) -> tuple[int, ...]:
    return tuple(JOINT_INDEX[n] for n in names)


def _hand(side: str) -> tuple[int, ...]:
    return _idx(*(n for n in _HAND_NAMES if n.startswith(f"{side}_")))


#: Named joint groups. ``feet`` is in foot-contact order: left ankle, left foot (toe), right ankle, right foot.
JOINT_GROUPS: MappingProxyType[str, tuple[int, ...]] = MappingProxyType(
    {
        "body": tuple(range(22)),
        "spine": _idx("pelvis", "spine1", "spine2", "spine3"),
        "head": _idx("neck", "head", "jaw", "left_eye", "right_eye"),
        "eyes": _idx("left_eye", "right_eye"),
        "left_arm": _idx("left_collar", "left_shoulder", "left_elbow", "left_wrist"),
        "right_arm": _idx("right_collar", "right_shoulder", "right_elbow", "right_wrist"),
        "left_leg": _idx("left_hip", "left_knee", "left_ankle", "left_foot"),
        "right_leg": _idx("right_hip", "right_knee", "right_ankle", "right_foot"),
        "feet": _idx("left_ankle", "left_foot", "right_ankle", "right_foot"),
        "left_hand": _hand("left"),
        "right_hand": _hand("right"),
        "hands": _hand("left") + _hand("right"),
    }
)
#: Joints whose rotation the MC-Bench layout does not store (posed with the identity).
UNSTORED_JOINTS: tuple[int, ...] = JOINT_GROUPS["eyes"]


def joint_group(name: str) -> tuple[int, ...]:
    """Indices of a named joint group, with an error listing the valid names."""
    try:
        return JOINT_GROUPS[name]
    except KeyError:
        raise KeyError(f"unknown joint group {name!r}; expected one of {', '.join(JOINT_GROUPS)}") from None


def joint_index(name: str) -> int:
    """Index of an SMPL-X joint name, with an error that says where the names are listed."""
    try:
        return JOINT_INDEX[name]
    except KeyError:
        raise KeyError(f"unknown SMPL-X joint {name!r}; see motioncraft.skeleton.JOINT_NAMES") from None
