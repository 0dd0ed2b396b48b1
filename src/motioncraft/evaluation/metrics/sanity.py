"""Motion-sanity metrics: what a person sees in a motion that R-Precision and FID do not.

All of them read **raw** (denormalised) ``(B, F, 322)`` MC-Bench motions: Y up, metres, ``fps`` frames a second
(30 by default), with world joint positions from :func:`motioncraft.skeleton.joint_positions` (the motion's own
betas, flat hand mean). ``frame_mask (B, F)`` marks the valid frames of padded batches; a difference over ``k``
frames counts only where all ``k + 1`` frames are valid. Definitions and units:

* **root travel** (m): ground-plane ``(x, z)`` distance between the first and the last valid frame's root
  translation (values 309:312). A walk out and back travels 0.
* **root step** (cm/frame): mean over frames of ``|trans[f+1] - trans[f]|`` (3-D).
* **root jitter** (cm/frame): mean of ``|trans[f+1] - 2 trans[f] + trans[f-1]|``, the high-pass part of the
  step. A walk at constant speed has 0; a root shaking by ``±a`` every frame has ``4a`` (step ``2a``).
* **body angular speed** (rad/s): mean over frames and the 21 body joints (values 3:66) of the geodesic angle
  between consecutive frames' local joint rotations, times ``fps``.
* **joint jerk** (m/s³): mean over frames and the 22 body joints (pelvis to wrists) of the norm of the third
  difference of their world positions, times ``fps³``.
* **foot skating ratio**: the ratio of GMD (Karunratanakul et al., ICCV 2023), used by OmniControl: the fraction
  of frame pairs in which a toe joint (``left_foot``/``right_foot``) is within :data:`SKATE_HEIGHT` (5 cm) of
  the floor in both frames and moves horizontally faster than :data:`SKATE_SPEED` (0.5 m/s), both between the
  two frames and on average over a centred window of :data:`SKATE_WINDOW_SECONDS` (zero-padded at the ends).
  GMD measures the toe joint's height above a floor at the level of the lowest joint (HumanML3D's); here it
  is the height of the sole under the toe (see *foot heights*), the same for a body of neutral shape.
  GMD's window is 5 frames at HumanML3D's 20 fps; the speed is in m/s, so it carries over unchanged, and the
  window keeps its duration: the nearest odd frame count, 7 frames at 30 fps (5 at 20 fps). The ratio pools
  all frame pairs of all sequences (GMD averages per-sequence ratios of equal-length padded clips).
* **foot lift** (cm): mean over frames of the height difference between the two feet, each foot's height being
  the lower of its two soles (ankle, toe; see *foot heights*). A person standing, or gliding with both feet on the
  floor, scores 0; walking, running and dancing raise one foot while the other stands (the synthetic dataset's real walks:
  about 6 cm). It is what the skating ratio misses: a body that travels without stepping.
* **ground penetration** (cm): mean depth of the lowest sole point under the foot joints (ankles, toes; see
  *foot heights*) below the floor over the frames where it is below, and the fraction of such frames.
* **motion energy ratio**: mean joint speed (m/s) of the generated motions over that of the real ones, for the
  22 body joints and separately for the 30 finger joints (world positions).

**Foot heights** (:func:`sole_heights`) are the heights of the soles under the four contact joints (ankles,
toes): each joint's y minus its rest height above the sole for the motion's own body shape (SMPL-X
``rest_joints`` and ``rest_stature``: 1.8 cm for the neutral toe joint, 7.6 cm for the ankle), so that bodies
of different shapes standing on the same floor measure the same.

**The floor** is a height (y, metres) at sole level, passed by the caller (our datasets stand on y = 0).
:func:`motioncraft.skeleton.floor_height` estimates a floor from the motion itself, which hides penetration (a
body sunk 3 cm gets its floor 3 cm lower), so score generated motions against the floor of the real data:
:func:`reference_floor` gives each real sequence's, the 5 % quantile over frames of its lowest sole height;
take their median.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor
from torchmetrics import Metric
from torchmetrics.utilities import dim_zero_cat

from motioncraft.geometry.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from motioncraft.motion.layout import FPS, FRAME_DIM, NUM_BODY_JOINTS, SLICES
from motioncraft.skeleton.contact import CONTACT_JOINTS, DEFAULT_FLOOR_QUANTILE
from motioncraft.skeleton.fk import joint_positions
from motioncraft.skeleton.kinematic_tree import JOINT_GROUPS, JOINT_INDEX, NUM_JOINTS
from motioncraft.skeleton.rest_pose import rest_joints, rest_stature

__all__ = [
    "BODY_SPEED_JOINTS",
    "HAND_SPEED_JOINTS",
    "SKATE_HEIGHT",
    "SKATE_JOINTS",
    "SKATE_SPEED",
    "SKATE_WINDOW_SECONDS",
    "BodyAngularSpeed",
    "FootLift",
    "FootSkatingRatio",
    "GroundPenetration",
    "JointJerk",
    "MotionEnergyRatio",
    "RootJitter",
    "RootStep",
    "RootTravel",
    "body_angular_speeds",
    "foot_lifts",
    "foot_skating",
    "ground_penetration",
    "joint_jerks",
    "joint_speeds",
    "reference_floor",
    "root_jitters",
    "root_steps",
    "root_travel",
    "skate_window",
    "sole_heights",
]

#: world joints whose speed and jerk are "the body": pelvis, legs, spine, head, arms (SMPL-X 0..21)
BODY_SPEED_JOINTS: tuple[int, ...] = JOINT_GROUPS["body"]
#: the 30 finger joints (left hand first)
HAND_SPEED_JOINTS: tuple[int, ...] = JOINT_GROUPS["hands"]
#: GMD's skating joints: the toe joints
SKATE_JOINTS: tuple[int, ...] = (JOINT_INDEX["left_foot"], JOINT_INDEX["right_foot"])
_SKATE_CONTACTS = [CONTACT_JOINTS.index(j) for j in SKATE_JOINTS]  # their columns in sole_heights
#: a toe joint closer to the floor than this (m) in both frames of a pair is in contact (GMD)
SKATE_HEIGHT = 0.05
#: a contact moving horizontally faster than this (m/s) skates (GMD)
SKATE_SPEED = 0.5
#: GMD's averaging window, 5 frames at 20 fps, as a duration
SKATE_WINDOW_SECONDS = 0.25
_CM = 100.0


# ------------------------------------------------------------------------------------------------ helpers
def _check_motion(motion: Tensor) -> None:
    if motion.dim() != 3 or motion.shape[-1] != FRAME_DIM:
        raise ValueError(f"expected raw motions (B, F, {FRAME_DIM}), got {tuple(motion.shape)}")


def _check_joints(joints: Tensor) -> None:
    if joints.dim() != 4 or joints.shape[-2:] != (NUM_JOINTS, 3):
        raise ValueError(f"expected world joints (B, F, {NUM_JOINTS}, 3), got {tuple(joints.shape)}")


def _frames(x: Tensor, frame_mask: Tensor | None) -> Tensor:
    """``frame_mask`` as bool ``(B, F)`` (all frames when None), checked against ``x`` ``(B, F, ...)``."""
    b, f = x.shape[:2]
    if frame_mask is None:
        return torch.ones(b, f, dtype=torch.bool, device=x.device)
    if tuple(frame_mask.shape) != (b, f):
        raise ValueError(f"frame_mask must be ({b}, {f}), got {tuple(frame_mask.shape)}")
    return frame_mask.to(device=x.device, dtype=torch.bool)


def _runs(frame_mask: Tensor, k: int) -> Tensor:
    """``(B, F - k)``: True where frames ``f .. f + k`` are all valid (a ``k``-th difference is defined)."""
    f = frame_mask.shape[1]
    if f <= k:
        return frame_mask.new_zeros(frame_mask.shape[0], 0)
    out = frame_mask[:, : f - k].clone()
    for i in range(1, k + 1):
        out &= frame_mask[:, i : f - k + i]
    return out


def _trans(motion: Tensor) -> Tensor:
    return motion[..., SLICES["trans"]].double()


def _first_last(frame_mask: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """Index of each row's first and last valid frame, and whether the row has any."""
    f = frame_mask.shape[1]
    idx = torch.arange(f, device=frame_mask.device).expand_as(frame_mask)
    first = torch.where(frame_mask, idx, f).amin(1).clamp_max(f - 1)
    last = torch.where(frame_mask, idx, -1).amax(1).clamp_min(0)
    return first, last, frame_mask.any(1)


# ------------------------------------------------------------------------------------------------ functional
def root_travel(motion: Tensor, frame_mask: Tensor | None = None) -> Tensor:
    """``(B,)`` metres: ground-plane distance from the first to the last valid frame's root translation."""
    _check_motion(motion)
    mask = _frames(motion, frame_mask)
    trans = _trans(motion)
    first, last, _ = _first_last(mask)
    rows = torch.arange(motion.shape[0], device=motion.device)
    delta = trans[rows, last] - trans[rows, first]
    return torch.linalg.vector_norm(delta[:, [0, 2]], dim=-1)


def root_steps(motion: Tensor, frame_mask: Tensor | None = None) -> tuple[Tensor, Tensor]:
    """``(steps (B, F-1) metres/frame, valid (B, F-1))``: 3-D norm of the root translation's first difference."""
    _check_motion(motion)
    mask = _frames(motion, frame_mask)
    trans = _trans(motion)
    return torch.linalg.vector_norm(trans[:, 1:] - trans[:, :-1], dim=-1), _runs(mask, 1)


def root_bobs(motion: Tensor, frame_mask: Tensor | None = None) -> tuple[Tensor, Tensor]:
    """``(bob (B, F-1) metres/frame, valid (B, F-1))``: the root height's frame-to-frame change, ``|Δy|``.

    The vertical part of :func:`root_steps`: a root that shakes up and down by a few millimetres every frame
    shows as a root step as large as a slow walk's, so this says which of the two it is."""
    _check_motion(motion)
    mask = _frames(motion, frame_mask)
    height = _trans(motion)[..., 1]
    return (height[:, 1:] - height[:, :-1]).abs(), _runs(mask, 1)


def root_jitters(motion: Tensor, frame_mask: Tensor | None = None) -> tuple[Tensor, Tensor]:
    """``(jitter (B, F-2) metres/frame, valid)``: norm of ``trans[f+1] - 2 trans[f] + trans[f-1]``."""
    _check_motion(motion)
    mask = _frames(motion, frame_mask)
    trans = _trans(motion)
    second = trans[:, 2:] - 2.0 * trans[:, 1:-1] + trans[:, :-2]
    return torch.linalg.vector_norm(second, dim=-1), _runs(mask, 2)


def body_angular_speeds(motion: Tensor, frame_mask: Tensor | None = None, fps: float = FPS) -> tuple[Tensor, Tensor]:
    """``(speeds (B, F-1, 21) rad/s, valid (B, F-1))``: geodesic angle between consecutive frames' local rotations
    of the 21 body joints (values 3:66), times ``fps``."""
    _check_motion(motion)
    mask = _frames(motion, frame_mask)
    rotations = axis_angle_to_matrix(motion[..., SLICES["pose_body"]].double().unflatten(-1, (NUM_BODY_JOINTS, 3)))
    relative = rotations[:, :-1].transpose(-1, -2) @ rotations[:, 1:]  # R_f^T R_{f+1}
    angle = torch.linalg.vector_norm(matrix_to_axis_angle(relative), dim=-1)  # in [0, pi], stable near 0
    return angle * fps, _runs(mask, 1)


def joint_speeds(
    joints: Tensor, frame_mask: Tensor | None = None, fps: float = FPS, joint_ids: tuple[int, ...] = BODY_SPEED_JOINTS
) -> tuple[Tensor, Tensor]:
    """``(speeds (B, F-1, J) m/s, valid (B, F-1))`` of world joints ``(B, F, 55, 3)`` (first difference × fps)."""
    _check_joints(joints)
    mask = _frames(joints, frame_mask)
    p = joints[:, :, list(joint_ids)].double()
    return torch.linalg.vector_norm(p[:, 1:] - p[:, :-1], dim=-1) * fps, _runs(mask, 1)


def joint_jerks(
    joints: Tensor, frame_mask: Tensor | None = None, fps: float = FPS, joint_ids: tuple[int, ...] = BODY_SPEED_JOINTS
) -> tuple[Tensor, Tensor]:
    """``(jerk (B, F-3, J) m/s³, valid (B, F-3))``: norm of the third difference of world positions × fps³."""
    _check_joints(joints)
    mask = _frames(joints, frame_mask)
    p = joints[:, :, list(joint_ids)].double()
    third = p[:, 3:] - 3.0 * p[:, 2:-1] + 3.0 * p[:, 1:-2] - p[:, :-3]
    return torch.linalg.vector_norm(third, dim=-1) * fps**3, _runs(mask, 3)


def skate_window(fps: float = FPS) -> int:
    """Frames of the skating speed average: :data:`SKATE_WINDOW_SECONDS` rounded to an odd count (5 at 20 fps,
    7 at 30 fps), so that the average stays centred."""
    return 2 * int(math.floor(SKATE_WINDOW_SECONDS * fps / 2)) + 1


def sole_heights(motion: Tensor, joints: Tensor) -> Tensor:
    """``(B, F, 4)`` metres: height of the sole under each contact joint (left ankle, left toe, right ankle, right
    toe) of a raw motion with world joints ``joints`` (B, F, 55, 3): the joint's y minus its rest height above the
    sole of the body of that frame's betas."""
    _check_motion(motion)
    _check_joints(joints)
    betas = motion[..., SLICES["betas"]].double()
    contacts = list(CONTACT_JOINTS)
    clearance = rest_joints(betas)[..., contacts, 1] - rest_stature(betas).sole[..., None]
    return joints[:, :, contacts, 1].double() - clearance.to(joints.device)


def foot_skating(
    joints: Tensor,
    heights: Tensor,
    frame_mask: Tensor | None = None,
    *,
    floor: float = 0.0,
    fps: float = FPS,
    height: float = SKATE_HEIGHT,
    speed: float = SKATE_SPEED,
) -> tuple[Tensor, Tensor]:
    """``(skating (B, F-1) bool, valid (B, F-1))``: frame pairs in which either toe joint skates (GMD's test).

    ``heights`` are :func:`sole_heights` ``(B, F, 4)``. A toe skates between frames ``f`` and ``f+1`` when its
    sole is below ``floor + height`` in both, its horizontal speed between them exceeds ``speed`` m/s, and so
    does that speed averaged over :func:`skate_window` pairs centred on ``f`` (pairs outside the valid frames
    count as 0, like GMD's zero-padded ``uniform_filter1d``).
    """
    _check_joints(joints)
    mask = _frames(joints, frame_mask)
    valid = _runs(mask, 1)
    feet = joints[:, :, list(SKATE_JOINTS)].double()  # (B, F, 2, 3)
    planar = torch.linalg.vector_norm(feet[:, 1:, :, [0, 2]] - feet[:, :-1, :, [0, 2]], dim=-1) * fps  # (B, F-1, 2)
    planar = planar * valid[..., None]
    window = skate_window(fps)
    kernel = torch.full((1, 1, window), 1.0 / window, dtype=planar.dtype, device=planar.device)
    flat = planar.permute(0, 2, 1).reshape(-1, 1, planar.shape[1])
    average = (
        torch.nn.functional.conv1d(flat, kernel, padding=window // 2)
        .reshape(planar.shape[0], planar.shape[2], -1)
        .permute(0, 2, 1)
    )
    low = heights[..., _SKATE_CONTACTS] < floor + height  # (B, F, 2)
    contact = low[:, 1:] & low[:, :-1]
    skating = contact & (planar > speed) & (average > speed)
    return skating.any(-1) & valid, valid


def foot_lifts(heights: Tensor, frame_mask: Tensor | None = None) -> tuple[Tensor, Tensor]:
    """``(lift (B, F) metres, valid (B, F))``: ``|left - right|`` of each foot's lower sole (of :func:`sole_heights`
    ``(B, F, 4)``: left ankle, left toe, right ankle, right toe)."""
    if heights.dim() != 3 or heights.shape[-1] != len(CONTACT_JOINTS):
        raise ValueError(f"expected sole heights (B, F, {len(CONTACT_JOINTS)}), got {tuple(heights.shape)}")
    mask = _frames(heights, frame_mask)
    h = heights.double()
    return (h[..., :2].amin(-1) - h[..., 2:].amin(-1)).abs(), mask


def ground_penetration(
    heights: Tensor, frame_mask: Tensor | None = None, *, floor: float = 0.0
) -> tuple[Tensor, Tensor]:
    """``(depth (B, F) metres, valid (B, F))``: how far the lowest of the :func:`sole_heights` ``(B, F, 4)`` is
    below ``floor`` (0 above it)."""
    mask = _frames(heights, frame_mask)
    return (floor - heights.double().amin(-1)).clamp_min(0.0), mask


def reference_floor(
    heights: Tensor, frame_mask: Tensor | None = None, quantile: float = DEFAULT_FLOOR_QUANTILE
) -> Tensor:
    """``(B,)`` floor heights of real sequences from their :func:`sole_heights` ``(B, F, 4)``: the ``quantile``
    over valid frames of the lowest sole (as :func:`motioncraft.skeleton.floor_height` does for joints). Take
    their median as a dataset's floor."""
    mask = _frames(heights, frame_mask)
    lowest = heights.double().amin(-1)
    out = []
    for row, valid in zip(lowest, mask, strict=True):  # one quantile per sequence, over its own frames
        if not valid.any():
            raise ValueError("a sequence has no valid frame")
        out.append(torch.quantile(row[valid], quantile))
    return torch.stack(out)


# ------------------------------------------------------------------------------------------------ metrics
class _FrameMean(Metric):
    """Mean of a per-frame quantity over all valid frames of all sequences (frame-weighted)."""

    is_differentiable = False
    full_state_update = False
    #: key of the value in ``compute()`` and the factor from the functional's unit to the reported one
    key: str = ""
    scale: float = 1.0
    #: needs world joint positions (computed by forward kinematics unless passed to ``update``)
    needs_joints: bool = True

    total: Tensor
    num_frames: Tensor
    num_sequences: Tensor

    def __init__(self, fps: float = FPS, **kwargs) -> None:
        super().__init__(**kwargs)
        if not (isinstance(fps, int | float) and math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be a positive number, got {fps!r}")
        self.fps = float(fps)
        self.add_state("total", torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("num_frames", torch.zeros((), dtype=torch.long), dist_reduce_fx="sum")
        self.add_state("num_sequences", torch.zeros((), dtype=torch.long), dist_reduce_fx="sum")

    def _values(self, motion: Tensor, joints: Tensor | None, frame_mask: Tensor | None) -> tuple[Tensor, Tensor]:
        raise NotImplementedError

    def update(self, motion: Tensor, frame_mask: Tensor | None = None, *, joints: Tensor | None = None) -> None:
        """``motion (B, F, 322)`` raw; ``joints (B, F, 55, 3)`` its world joints if already computed."""
        _check_motion(motion)
        if self.needs_joints and joints is None:
            joints = joint_positions(motion.detach().double())
        values, valid = self._values(motion.detach(), None if joints is None else joints.detach(), frame_mask)
        if values.dim() > valid.dim():  # per joint: average the joints of each frame
            values = values.mean(-1)
        self.total += (values.double() * valid).sum()
        self.num_frames += valid.sum()
        self.num_sequences += valid.any(-1).sum()

    def compute(self) -> dict[str, Tensor]:
        if int(self.num_frames) == 0:
            raise ValueError(f"{type(self).__name__} is undefined: no sequence had enough valid frames")
        return {
            self.key: self.total / self.num_frames * self.scale,
            "num_frames": self.num_frames.clone(),
            "num_sequences": self.num_sequences.clone(),
        }


class RootStep(_FrameMean):
    """Mean root step, cm/frame: ``update(motion (B, F, 322), frame_mask)``, ``compute() -> {"root_step",
    "num_frames", "num_sequences"}`` (``num_frames`` counts frame pairs)."""

    key, scale, needs_joints = "root_step", _CM, False

    def _values(self, motion, joints, frame_mask):
        return root_steps(motion, frame_mask)


class RootBob(_FrameMean):
    """Mean vertical root step, cm/frame: ``compute() -> {"root_bob", "num_frames", "num_sequences"}``."""

    key, scale, needs_joints = "root_bob", _CM, False

    def _values(self, motion, joints, frame_mask):
        return root_bobs(motion, frame_mask)


class RootJitter(_FrameMean):
    """Mean root jitter (second difference), cm/frame: ``compute() -> {"root_jitter", "num_frames", ...}``."""

    key, scale, needs_joints = "root_jitter", _CM, False

    def _values(self, motion, joints, frame_mask):
        return root_jitters(motion, frame_mask)


class BodyAngularSpeed(_FrameMean):
    """Mean angular speed of the 21 body joints, rad/s: ``compute() -> {"body_angular_speed", ...}``."""

    key, needs_joints = "body_angular_speed", False

    def _values(self, motion, joints, frame_mask):
        return body_angular_speeds(motion, frame_mask, self.fps)


class JointJerk(_FrameMean):
    """Mean jerk of the 22 body joints, m/s³: ``compute() -> {"joint_jerk", ...}``."""

    key = "joint_jerk"

    def _values(self, motion, joints, frame_mask):
        return joint_jerks(joints, frame_mask, self.fps)


class FootSkatingRatio(_FrameMean):
    """GMD's foot skating ratio over all frame pairs (see :func:`foot_skating`; ``floor`` in metres at sole
    level): ``compute() -> {"foot_skating", "num_frames", "num_sequences"}``."""

    key = "foot_skating"

    def __init__(self, floor: float = 0.0, fps: float = FPS, **kwargs) -> None:
        super().__init__(fps=fps, **kwargs)
        self.floor = float(floor)

    def _values(self, motion, joints, frame_mask):
        heights = sole_heights(motion, joints)
        skating, valid = foot_skating(joints, heights, frame_mask, floor=self.floor, fps=self.fps)
        return skating.double(), valid


class FootLift(_FrameMean):
    """Mean height difference between the feet, cm (see :func:`foot_lifts`): ``compute() -> {"foot_lift", ...}``."""

    key, scale = "foot_lift", _CM

    def _values(self, motion, joints, frame_mask):
        return foot_lifts(sole_heights(motion, joints), frame_mask)


class GroundPenetration(Metric):
    """Ground penetration against a fixed ``floor`` (metres, sole level): ``update(motion, frame_mask, *,
    joints=None)``, ``compute() -> {"penetration" (cm, mean depth over penetrating frames; 0 when none),
    "penetration_frames" (fraction of valid frames below the floor), "num_frames", "num_sequences"}``."""

    is_differentiable = False
    higher_is_better = False
    full_state_update = False

    depth: Tensor
    below: Tensor
    num_frames: Tensor
    num_sequences: Tensor

    def __init__(self, floor: float = 0.0, **kwargs) -> None:
        super().__init__(**kwargs)
        self.floor = float(floor)
        self.add_state("depth", torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("below", torch.zeros((), dtype=torch.long), dist_reduce_fx="sum")
        self.add_state("num_frames", torch.zeros((), dtype=torch.long), dist_reduce_fx="sum")
        self.add_state("num_sequences", torch.zeros((), dtype=torch.long), dist_reduce_fx="sum")

    def update(self, motion: Tensor, frame_mask: Tensor | None = None, *, joints: Tensor | None = None) -> None:
        _check_motion(motion)
        joints = joint_positions(motion.detach().double()) if joints is None else joints.detach()
        depth, valid = ground_penetration(sole_heights(motion.detach(), joints), frame_mask, floor=self.floor)
        below = (depth > 0) & valid
        self.depth += (depth * below).sum()
        self.below += below.sum()
        self.num_frames += valid.sum()
        self.num_sequences += valid.any(-1).sum()

    def compute(self) -> dict[str, Tensor]:
        if int(self.num_frames) == 0:
            raise ValueError("GroundPenetration is undefined: no valid frame")
        depth = self.depth / self.below.clamp_min(1) * _CM
        return {
            "penetration": depth,
            "penetration_frames": self.below.double() / self.num_frames,
            "num_frames": self.num_frames.clone(),
            "num_sequences": self.num_sequences.clone(),
        }


class RootTravel(Metric):
    """Root travel per sequence, metres: ``update(motion, frame_mask)``, ``compute() -> {"root_travel" (mean),
    "root_travel_median", "num_sequences"}``; :attr:`travels` holds every sequence's value in update order."""

    is_differentiable = False
    full_state_update = False

    values: list[Tensor]

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.add_state("values", [], dist_reduce_fx="cat")

    def update(self, motion: Tensor, frame_mask: Tensor | None = None) -> None:
        travel = root_travel(motion.detach(), frame_mask)
        if frame_mask is not None:
            travel = travel[_frames(motion, frame_mask).any(1)]
        self.values.append(travel.double())

    @property
    def travels(self) -> Tensor:
        return dim_zero_cat(self.values) if self.values else torch.zeros(0, dtype=torch.float64)

    def compute(self) -> dict[str, Tensor]:
        travels = self.travels
        if travels.numel() == 0:
            raise ValueError("RootTravel is undefined: no sequence")
        return {
            "root_travel": travels.mean(),
            "root_travel_median": travels.quantile(0.5),  # the mean of the middle two for an even count
            "num_sequences": torch.tensor(travels.numel()),
        }


class MotionEnergyRatio(Metric):
    """Generated over real mean joint speed (m/s), body and fingers.

    ``update(motion (B, F, 322), frame_mask, *, real: bool, joints=None, has_hands=None)``: ``has_hands (B,)``
    says which items' ground truth has finger data (others add nothing to the hand speeds, on both sides).
    ``compute() -> {"energy_body", "energy_hands" (NaN when no item had hands), "speed_body_real",
    "speed_body_generated", "speed_hands_real", "speed_hands_generated", "num_frames_real",
    "num_frames_generated"}``; speeds are means over valid frame pairs and joints.
    """

    is_differentiable = False
    full_state_update = False

    sums: Tensor  # (2 real/generated, 2 body/hands)
    frames: Tensor  # (2, 2)

    def __init__(self, fps: float = FPS, **kwargs) -> None:
        super().__init__(**kwargs)
        self.fps = float(fps)
        self.add_state("sums", torch.zeros(2, 2, dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("frames", torch.zeros(2, 2, dtype=torch.long), dist_reduce_fx="sum")

    def update(
        self,
        motion: Tensor,
        frame_mask: Tensor | None = None,
        *,
        real: bool,
        joints: Tensor | None = None,
        has_hands: Tensor | None = None,
    ) -> None:
        _check_motion(motion)
        joints = joint_positions(motion.detach().double()) if joints is None else joints.detach()
        side = 0 if real else 1
        hands = torch.ones(motion.shape[0], dtype=torch.bool, device=motion.device) if has_hands is None else has_hands
        for part, (ids, rows) in enumerate(((BODY_SPEED_JOINTS, None), (HAND_SPEED_JOINTS, hands.bool()))):
            speeds, valid = joint_speeds(joints, frame_mask, self.fps, ids)
            if rows is not None:
                valid = valid & rows.to(valid.device)[:, None]
            self.sums[side, part] += (speeds.mean(-1) * valid).sum()
            self.frames[side, part] += valid.sum()

    def compute(self) -> dict[str, Tensor]:
        if int(self.frames[0, 0]) == 0 or int(self.frames[1, 0]) == 0:
            raise ValueError("MotionEnergyRatio needs real and generated motions with at least 2 valid frames")
        speed = self.sums / self.frames.clamp_min(1)
        speed = torch.where(self.frames > 0, speed, torch.full_like(speed, math.nan))
        return {
            "energy_body": speed[1, 0] / speed[0, 0],
            "energy_hands": speed[1, 1] / speed[0, 1],
            "speed_body_real": speed[0, 0],
            "speed_body_generated": speed[1, 0],
            "speed_hands_real": speed[0, 1],
            "speed_hands_generated": speed[1, 1],
            "num_frames_real": self.frames[0, 0].clone(),
            "num_frames_generated": self.frames[1, 0].clone(),
        }
