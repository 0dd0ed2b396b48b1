"""Post-processing of sampled motion: frame-to-frame jitter filtered out (``cleanup="smooth"``), the body stood on
the floor (``cleanup="floor"``) and foot sliding removed (``cleanup="feet"``).

**Smooth.** A small denoiser leaves part of the last sampling steps' noise in its output: the body shakes from
frame to frame, at several times the real motion's jerk (benchmarks/RESULTS.md, "Jitter filtered
out"). :func:`cleanup_smooth` low-passes every present value over time with the filter biomechanics uses for
captured markers (Winter, *Biomechanics and Motor Control of Human Movement*): a 2nd-order Butterworth run
forwards and backwards (zero phase, 4th-order roll-off; ``scipy.signal.butter`` + ``sosfiltfilt``) at
:data:`SMOOTH_CUTOFF` Hz. Rotations are filtered as rotation matrices and projected back onto the nearest
rotation (an SVD), so there is no angle wrap or quaternion sign to unwind; translation, expression and shape
values are filtered as they are. At 6 Hz the filter keeps 96 % of a 3 Hz motion's amplitude and 3 % of a 10 Hz one,
and removes a frame-to-frame alternation (15 Hz at 30 fps). Human motion has little above 6 Hz, so a captured
clip changes little (RESULTS.md has the figures).

**Floor.** A denoiser that prices the root height as one value of 322 can place the whole body centimetres off
the floor: the small models sink it 1-8 cm, so the feet are under the floor in most frames (benchmarks/RESULTS.md,
"Feet under the floor"). :func:`cleanup_floor` moves the whole motion up or down by one constant so that its
soles stand on the floor: the floor is estimated from the motion as the dataset converters estimate it from capture
(HumanML3D's convention: the 5 % quantile over frames of the lowest foot joint,
:func:`motioncraft.skeleton.floor_height`), lowered by the toe joint's rest height above the sole. Nothing else
changes: the pose, the ground-plane path and the height's frame-to-frame motion are the sampled ones, so a jump
still leaves the floor.

**Feet.** Generated motion often *skates*: a foot on the floor slides along it (the ``foot_skating`` ratio of
``motioncraft eval``). The cleanup

1. **detects contacts** per toe joint (``left_foot``/``right_foot``) with hysteresis: a toe enters contact when the
   sole under it is within :data:`ENTER_HEIGHT` of the floor (y = 0 by default, as for the ``foot_skating``
   ratio: a hovering foot is not planted) and slower than :data:`ENTER_SPEED` horizontally, stays in contact while within :data:`STAY_HEIGHT` and slower
   than :data:`STAY_SPEED`, and a contact shorter than :data:`MIN_CONTACT_FRAMES` is dropped. The speed limits
   are well above the skating test's 0.5 m/s on purpose: a sliding foot *is* fast, and a swing foot (2-5 m/s)
   is high;
2. **pins** each contact span's toe where it lands (ground plane only, height untouched); the pin may creep
   after the clip's toe at :data:`CREEP_SPEED` and gives way beyond :data:`MAX_CORRECTION` (a weak model's
   "planted" foot the body walks away from is not held), and the correction eases in and out over
   :data:`BLEND_FRAMES` frames on either side (smoothstep);
3. **solves two-bone IK** on hip, knee and ankle so that the ankle moves by the toe's correction: the knee
   bends in its own plane to the new hip-ankle distance, the hip turns the leg by the shortest arc onto the
   target (the knee keeps pointing where it pointed), and the ankle's local rotation is recomputed so that
   the foot keeps its world orientation, so the toe lands on its pin.

The root and every other joint are left exactly as they were, and so are the legs outside the contact spans
and their blends. Root correction (shifting the whole body so a planted foot stays put) was the alternative:
it also moves the arms, head and the other foot, and when both feet slide differently it cannot pin both, so
it is not used (benchmarks/RESULTS.md, "Foot-contact cleanup", has the cleanup's figures). A target beyond the
leg's reach leaves the leg straight, pointing at it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from torch import Tensor

from motioncraft.errors import ConfigError
from motioncraft.geometry.rotations import axis_angle_to_matrix, matrix_to_axis_angle, nearest_rotation
from motioncraft.motion.layout import FPS, FRAME_DIM, ROTATION_SLICES, SLICES, joint_dims
from motioncraft.motion.motion import Motion
from motioncraft.motion.representation import HEIGHT_DIM
from motioncraft.skeleton.contact import sole_floor_height
from motioncraft.skeleton.fk import motion_forward_kinematics
from motioncraft.skeleton.kinematic_tree import JOINT_GROUPS, JOINT_INDEX, PARENTS
from motioncraft.skeleton.rest_pose import rest_joints, rest_stature

__all__ = [
    "BLEND_FRAMES",
    "CLEANUPS",
    "CREEP_SPEED",
    "ENTER_HEIGHT",
    "ENTER_SPEED",
    "LEG_JOINTS",
    "MAX_CORRECTION",
    "MIN_CONTACT_FRAMES",
    "SMOOTH_CUTOFF",
    "STAY_HEIGHT",
    "STAY_SPEED",
    "apply_cleanups",
    "cleanup_feet",
    "cleanup_feet_data",
    "cleanup_floor",
    "cleanup_names",
    "cleanup_smooth",
    "low_pass",
    "toe_contacts",
]

#: the cleanups ``generate(cleanup=...)`` and ``motioncraft generate --cleanup`` accept, in the order they run
#: (the floor is found from the filtered soles, and the feet are pinned where they touch the floor)
CLEANUPS: tuple[str, ...] = ("smooth", "floor", "feet")
#: the smooth cleanup's low-pass cutoff (Hz): Winter's for captured gait, well above a gesture's beat (1-3 Hz)
SMOOTH_CUTOFF = 6.0
#: a toe whose sole is this close (m) to the floor and slower than :data:`ENTER_SPEED` (m/s) starts a contact
ENTER_HEIGHT = 0.05
ENTER_SPEED = 1.0
#: a contact lasts while the sole stays this close (m) to the floor and the toe slower than :data:`STAY_SPEED` (m/s)
STAY_HEIGHT = 0.08
STAY_SPEED = 1.5
#: shorter contacts (frames) are a foot brushing the floor mid-swing, not a step
MIN_CONTACT_FRAMES = 3
#: how fast (m/s) a pinned toe may still creep after the clip's toe (a fifth of the skating test's 0.5 m/s)
CREEP_SPEED = 0.1
#: the farthest (m) a pin holds a toe from where the clip puts it; beyond, the pin gives way
MAX_CORRECTION = 0.15
#: frames on each side of a contact span over which the pin's correction eases in and out
BLEND_FRAMES = 4

_SIDES = ("left", "right")
#: the joints the cleanup may move (both legs: hip, knee, ankle, toe); every other joint keeps its position
LEG_JOINTS: tuple[int, ...] = JOINT_GROUPS["left_leg"] + JOINT_GROUPS["right_leg"]


def toe_contacts(
    toes: Tensor,
    heights: Tensor,
    fps: float = FPS,
    *,
    enter: tuple[float, float] = (ENTER_HEIGHT, ENTER_SPEED),
    stay: tuple[float, float] = (STAY_HEIGHT, STAY_SPEED),
    min_frames: int = MIN_CONTACT_FRAMES,
) -> Tensor:
    """``(F, T)`` bool contact labels of ``T`` toe joints from their world positions ``(F, T, 3)`` (Y up) and the
    heights ``(F, T)`` of the soles under them above the floor.

    Hysteresis on height and horizontal speed: ``enter`` ``(height m, speed m/s)`` starts a contact, ``stay``
    continues it; contacts shorter than ``min_frames`` are dropped.
    """
    if toes.ndim != 3 or toes.shape[-1] != 3 or heights.shape != toes.shape[:2]:
        raise ValueError(f"expected toes (F, T, 3) and heights (F, T), got {tuple(toes.shape)}, {tuple(heights.shape)}")
    height = heights.double()
    if toes.shape[0] < 2:
        speed = torch.zeros_like(height)
    else:
        (velocity,) = torch.gradient(toes[..., [0, 2]].double(), spacing=1.0 / fps, dim=0)
        speed = torch.linalg.vector_norm(velocity, dim=-1)
    start = (height < enter[0]) & (speed < enter[1])
    keep = (height < stay[0]) & (speed < stay[1])
    out = torch.zeros_like(start)
    for side in range(toes.shape[1]):
        on, span_start = False, 0
        for f in range(toes.shape[0] + 1):
            now = f < toes.shape[0] and bool(keep[f, side] if on else start[f, side])
            if now and not on:
                span_start = f
            if on and not now and f - span_start >= min_frames:
                out[span_start:f, side] = True
            on = now
    return out


def _spans(mask: Tensor) -> list[tuple[int, int]]:
    """``[start, stop)`` of each run of True in a 1-D bool tensor."""
    edges = torch.diff(torch.nn.functional.pad(mask.long(), (1, 1))).nonzero().flatten().tolist()
    return list(zip(edges[::2], edges[1::2], strict=True))


def _pin_offsets(toe: Tensor, contact: Tensor, fps: float, creep: float, reach: float, blend: int) -> Tensor:
    """``(F, 3)``: the ground-plane move that pins a toe ``(F, 3)`` during each contact span.

    The pin starts where the toe lands and follows it no faster than ``creep`` m/s, and never more than ``reach``
    metres away (a "contact" the body walks away from is not held: the pin gives way, and what is left over is
    what the clip itself does). The correction at each span edge fades to 0 over ``blend`` frames outside it
    (smoothstep); where two fades overlap their weighted mean is taken.
    """
    frames = toe.shape[0]
    plane = toe[:, [0, 2]]
    total = toe.new_zeros(frames, 3)
    weight = toe.new_zeros(frames)
    inside = toe.new_zeros(frames, dtype=torch.bool)
    step = creep / fps
    for a, b in _spans(contact):
        pin = plane[a].clone()
        for f in range(a, b):
            move = plane[f] - pin
            pin = pin + move * min(1.0, step / max(float(torch.linalg.vector_norm(move)), 1e-12))
            off = pin - plane[f]
            far = float(torch.linalg.vector_norm(off))
            if far > reach:
                off = off * (reach / far)
                pin = plane[f] + off
            total[f, [0, 2]] = off
        inside[a:b] = True
        for d in range(1, blend + 1):
            w = 1.0 - d / (blend + 1)
            w = w * w * (3.0 - 2.0 * w)  # smoothstep: no kink where the fade meets the span
            for f, edge in ((a - d, total[a]), (b - 1 + d, total[b - 1])):
                if 0 <= f < frames and not inside[f]:
                    total[f] += w * edge
                    weight[f] += w
    outside = ~inside & (weight > 1.0)
    total[outside] /= weight[outside, None]
    return total


def _rotation_between(u: Tensor, v: Tensor) -> Tensor:
    """``(..., 3, 3)``: the shortest-arc rotation taking direction ``u`` to ``v`` (``(..., 3)``)."""
    u = u / torch.linalg.vector_norm(u, dim=-1, keepdim=True).clamp_min(1e-12)
    v = v / torch.linalg.vector_norm(v, dim=-1, keepdim=True).clamp_min(1e-12)
    axis = torch.linalg.cross(u, v)
    sin = torch.linalg.vector_norm(axis, dim=-1, keepdim=True)
    angle = torch.atan2(sin, (u * v).sum(-1, keepdim=True))
    return axis_angle_to_matrix(axis / sin.clamp_min(1e-12) * angle)


def _angle(u: Tensor, v: Tensor) -> Tensor:
    return torch.atan2(torch.linalg.vector_norm(torch.linalg.cross(u, v), dim=-1), (u * v).sum(-1))


def _two_bone_ik(hip: Tensor, knee: Tensor, ankle: Tensor, target: Tensor, knee_rot: Tensor) -> tuple[Tensor, Tensor]:
    """World rotations ``(R_hip, R_knee)`` ``(N, 3, 3)`` to pre-multiply onto the hip's and knee's world rotations so
    that the ankle reaches ``target``. Positions ``(N, 3)``; ``knee_rot`` the knee's world rotation (its x axis is
    the hinge used when the leg is straight)."""
    thigh, shin = knee - hip, ankle - knee
    len_thigh, len_shin = (torch.linalg.vector_norm(v, dim=-1) for v in (thigh, shin))
    reach = torch.linalg.vector_norm(target - hip, dim=-1)
    reach = reach.clamp((len_thigh - len_shin).abs() + 1e-6, (len_thigh + len_shin) * (1 - 1e-6))
    # knee: bend in the leg's plane to the interior angle the law of cosines gives for the new reach
    current = _angle(-thigh, shin)  # interior angle between knee->hip and knee->ankle
    cos_wanted = (len_thigh**2 + len_shin**2 - reach**2) / (2 * len_thigh * len_shin)
    wanted = torch.acos(cos_wanted.clamp(-1.0, 1.0))
    normal = torch.linalg.cross(-thigh, shin)
    straight = torch.linalg.vector_norm(normal, dim=-1, keepdim=True) < 1e-6
    normal = torch.where(straight, -knee_rot[..., :, 0], normal)  # SMPL-X knees flex about +x
    normal = normal / torch.linalg.vector_norm(normal, dim=-1, keepdim=True)
    bend = axis_angle_to_matrix(normal * (wanted - current)[..., None])
    new_ankle = knee + (bend @ shin[..., None])[..., 0]
    # hip: the shortest arc from where the bent leg points to the target
    swing = _rotation_between(new_ankle - hip, target - hip)
    return swing, swing @ bend


def cleanup_feet_data(
    data: Tensor,
    fps: float = FPS,
    *,
    floor: float | None = 0.0,
    creep: float = CREEP_SPEED,
    reach: float = MAX_CORRECTION,
    blend: int = BLEND_FRAMES,
) -> tuple[Tensor, Tensor]:
    """Foot-contact cleanup of a raw ``(F, 322)`` motion: ``(cleaned (F, 322), toe contacts (F, 2) bool)``.

    ``floor`` is the floor's height (y, m, sole level; our datasets and models stand on 0); None estimates it
    from the motion (:func:`~motioncraft.skeleton.sole_floor_height`), which makes a hovering body "stand".
    Only the hip, knee and ankle rotations of the legs change (see the module docstring for how).
    """
    if data.ndim != 2 or data.shape[1] != FRAME_DIM:
        raise ValueError(f"expected a raw motion (F, {FRAME_DIM}), got {tuple(data.shape)}")
    work = data.double()
    fk = motion_forward_kinematics(work)
    pos, rot = fk.positions, fk.rotations
    toes = [JOINT_INDEX[f"{side}_foot"] for side in _SIDES]
    betas = work[:, SLICES["betas"]]
    clearance = rest_joints(betas)[:, toes, 1] - rest_stature(betas).sole[:, None]  # toe joint above its sole
    level = sole_floor_height(work, pos) if floor is None else float(floor)
    contacts = toe_contacts(pos[:, toes], pos[:, toes, 1] - clearance - level, fps)
    out = data.clone()
    for side_index, side in enumerate(_SIDES):
        hip_j, knee_j, ankle_j, toe_j = (JOINT_INDEX[f"{side}_{n}"] for n in ("hip", "knee", "ankle", "foot"))
        offset = _pin_offsets(pos[:, toe_j], contacts[:, side_index], fps, creep, reach, blend)
        frames = torch.linalg.vector_norm(offset, dim=-1) > 0
        if not frames.any():
            continue
        f = frames.nonzero().flatten()
        target = pos[f, ankle_j] + offset[f]
        swing, knee_turn = _two_bone_ik(pos[f, hip_j], pos[f, knee_j], pos[f, ankle_j], target, rot[f, knee_j])
        hip_world = swing @ rot[f, hip_j]
        knee_world = knee_turn @ rot[f, knee_j]
        parent = rot[f, PARENTS[hip_j]]
        local = {
            hip_j: parent.transpose(-1, -2) @ hip_world,
            knee_j: hip_world.transpose(-1, -2) @ knee_world,
            ankle_j: knee_world.transpose(-1, -2) @ rot[f, ankle_j],  # the foot keeps its world orientation
        }
        for joint, matrix in local.items():
            dims = joint_dims(joint)
            out[f, dims] = matrix_to_axis_angle(matrix).to(out.dtype)
    return out, contacts


def cleanup_feet(
    motion: Motion,
    *,
    floor: float | None = 0.0,
    creep: float = CREEP_SPEED,
    reach: float = MAX_CORRECTION,
    blend: int = BLEND_FRAMES,
) -> Motion:
    """``motion`` with foot sliding removed: toes pinned during contacts by leg IK (root and upper body untouched).

    Arguments as in :func:`cleanup_feet_data`.
    The result's ``meta["cleanup"]`` is ``"feet"``. See :mod:`motioncraft.motion.cleanup` for the method.
    """
    data, _ = cleanup_feet_data(motion.data, motion.fps, floor=floor, creep=creep, reach=reach, blend=blend)
    return _cleaned(motion, data, "feet")


def cleanup_floor(motion: Motion, *, floor: float = 0.0) -> Motion:
    """``motion`` moved up or down as a whole so that its soles stand on ``floor`` (y, metres).

    The shift is ``floor`` minus :func:`motioncraft.skeleton.sole_floor_height` of the motion with its betas
    averaged over frames (the one body that npz, BVH and glTF files carry); it is added to the root translation's
    height in every frame, and the result's ``meta["cleanup"]`` records ``"floor"``.
    """
    data = motion.data.clone()
    if motion.num_frames:
        body = motion.data.clone()
        body[:, SLICES["betas"]] = body[:, SLICES["betas"]].mean(0)  # a sampled motion's betas vary per frame
        data[:, HEIGHT_DIM] += floor - sole_floor_height(body)
    return _cleaned(motion, data, "floor")


def low_pass(x: Tensor, fps: float, cutoff: float = SMOOTH_CUTOFF) -> Tensor:
    """``x`` ``(F, ...)`` low-passed along frames: a 2nd-order Butterworth at ``cutoff`` Hz run forwards and
    backwards (zero phase), computed in float64 and returned in ``x``'s dtype. The ends are padded by odd reflection
    (``sosfiltfilt``'s default, which keeps a clip's end values and its end slopes); a clip shorter than the
    default pad is padded by what it has, and one of fewer than 3 frames is returned as it is."""
    _check_cutoff(cutoff, fps)
    frames = x.shape[0]
    if frames < 3:
        return x.clone()
    from scipy.signal import butter, sosfiltfilt  # scipy.signal takes about 1 s to import; only this needs it

    sos = butter(2, cutoff, fs=fps, output="sos")
    pad = min(frames - 1, 3 * (2 * len(sos) + 1))  # sosfiltfilt's default pad for sections of full order
    values = x.detach().cpu().double().reshape(frames, -1).numpy()
    out = sosfiltfilt(sos, values, axis=0, padlen=pad)
    return torch.from_numpy(out.copy()).reshape(x.shape).to(x.dtype).to(x.device)


def _check_cutoff(cutoff: float, fps: float) -> None:
    if not 0 < cutoff < fps / 2:
        raise ConfigError(
            f"the smoothing cutoff must be between 0 and half the frame rate ({fps / 2:g} Hz), got {cutoff:g}"
        )


def cleanup_smooth(motion: Motion, *, cutoff: float = SMOOTH_CUTOFF) -> Motion:
    """``motion`` with its frame-to-frame jitter filtered out: every present value low-passed at ``cutoff`` Hz
    (:func:`low_pass`), rotations as rotation matrices projected back onto the nearest rotation; absent values and
    clips of fewer than 3 frames are left as they are.

    Every frame may move, constrained ones too (a keyframe moves by what the filter takes from it: little for a
    pose held or reached smoothly, more for a pose snapped to in one frame). The result's ``meta["cleanup"]``
    records ``"smooth"``. See :mod:`motioncraft.motion.cleanup` for the method.
    """
    _check_cutoff(cutoff, motion.fps)
    assert motion.present is not None  # __post_init__ turns None into the all-present mask
    data = motion.data.clone()
    if motion.num_frames < 3:
        return _cleaned(motion, data, "smooth")
    present = motion.present.to(data.device)
    linear = present.clone()
    for name in ROTATION_SLICES:
        dims = SLICES[name]
        linear[dims] = False
        if bool(present[dims].any()):
            matrices = axis_angle_to_matrix(data[:, dims].double().unflatten(-1, (-1, 3)))
            rotations = nearest_rotation(low_pass(matrices, motion.fps, cutoff))
            data[:, dims] = matrix_to_axis_angle(rotations).flatten(-2).to(data.dtype)
    data[:, linear] = low_pass(data[:, linear], motion.fps, cutoff)
    data[:, ~present] = motion.data[:, ~present]
    return _cleaned(motion, data, "smooth")


def cleanup_names(cleanup: str | Sequence[str] | None) -> tuple[str, ...]:
    """The cleanups ``cleanup`` asks for, in the order they run: a name, comma-separated names or a sequence of
    names of :data:`CLEANUPS` (``None`` or empty: none). An unknown name is a :class:`ConfigError`."""
    if cleanup is None:
        return ()
    names = cleanup.split(",") if isinstance(cleanup, str) else list(cleanup)
    names = [n.strip() if isinstance(n, str) else n for n in names]
    unknown = [n for n in names if n not in CLEANUPS]
    if unknown:
        raise ConfigError(f"unknown cleanup {unknown[0]!r}; choose from {', '.join(CLEANUPS)}")
    return tuple(n for n in CLEANUPS if n in names)


def apply_cleanups(motion: Motion, cleanup: str | Sequence[str] | None) -> Motion:
    """``motion`` post-processed by each cleanup ``cleanup`` names (:func:`cleanup_names`), in :data:`CLEANUPS`
    order; ``meta["cleanup"]`` lists what ran, comma-separated."""
    for name in cleanup_names(cleanup):
        motion = _CLEANUP_FUNCTIONS[name](motion)
    return motion


def _cleaned(motion: Motion, data: Tensor, name: str) -> Motion:
    assert motion.present is not None  # __post_init__ turns None into the all-present mask
    done = [n for n in str(motion.meta.get("cleanup", "")).split(",") if n]
    meta = {**motion.meta, "cleanup": ",".join([*done, name])}
    return Motion(data.contiguous(), motion.fps, motion.present.clone(), meta)


_CLEANUP_FUNCTIONS: dict[str, Callable[[Motion], Motion]] = {
    "smooth": cleanup_smooth,
    "floor": cleanup_floor,
    "feet": cleanup_feet,
}
