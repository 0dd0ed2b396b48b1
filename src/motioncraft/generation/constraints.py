"""Training-free constraints on a generated motion: keyframes, in-betweening, body-part edits, root paths and
world-space joint targets, honoured by any backbone with any branches (README "Edit and constrain").

Every constraint is compiled (:func:`compile_constraints`) into one :class:`ConstraintPlan` over the output's
frames: raw world values that must hold (a ``(F, 322)`` value + mask, from keyframes, clips and kept parts),
ground-plane root positions (keyframes' and paths' x/z), headings, and joint targets. Each window of the
sampler then gets a :class:`WindowConstraint` in that window's model frame, which the sampler calls on every
``x_0`` prediction (:class:`motioncraft.diffusion.sampling.Correction`):

* **imputation** (MDM): values the model encodes per frame (joint rotations, root orientation about the
  window's anchor, height, face) are known values, replaced in ``x_t`` by their noised value before each
  denoiser call and in ``x_0`` after it, so the network fills the rest in around them;
* **path projection**: under ``root="velocity"`` the x/z slots hold per-frame steps and a position is a running
  sum of them, so a position at an isolated frame is no per-value imputation (under ``root="absolute"``, the
  paper's model space, it is one, and is imputed). Steps between consecutive known
  positions are imputed; otherwise each ``x_0`` is projected onto the positions: between two constrained frames
  the missing displacement is spread evenly over the free steps (the least-squares change), which is exact
  and costs no gradient;
* **heading**: a path's optional heading turns the root orientation about the vertical axis, tapered over a few
  neighbouring frames so that no frame jumps;
* **gradient guidance** (GMD, OmniControl) for joint targets, which depend on the whole kinematic chain: a few
  gradient steps on ``x_0`` through :meth:`decode_motion` and the batched forward kinematics
  (:func:`motioncraft.skeleton.fk.joint_positions`), the update smoothed over neighbouring frames.

After decoding, the values the plan fixes are written back exactly (they differ from the decoded ones by float
rounding of the running sum and the rotations only), so kept parts equal their source bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import torch
from torch import Tensor

from motioncraft.errors import ConfigError
from motioncraft.motion.layout import FPS, FRAME_DIM, PART_GROUPS, PART_NAMES, SLICES, parts_dims
from motioncraft.motion.motion import Motion
from motioncraft.motion.representation import Anchor, heading, rotate_about_up, rotate_vectors_about_up
from motioncraft.skeleton.kinematic_tree import JOINT_INDEX, JOINT_NAMES, UNSTORED_JOINTS

_TX, _TY, _TZ = SLICES["trans"].start, SLICES["trans"].start + 1, SLICES["trans"].start + 2
_ORIENT = SLICES["root_orient"]
#: values closer than this agree (two constraints setting one value)
_AGREE = 1e-5
#: a joint target and a whole-body keyframe on one frame agree within this distance (m)
_AGREE_JOINT = 0.01
#: joint-target guidance: gradient steps per sampling step (more on the last, whose x0 is the sample), step
#: size (normalised units), temporal smoothing of the update (frames)
_GUIDE_ITERS, _GUIDE_FINAL_ITERS, _GUIDE_LR, _GUIDE_SIGMA = 8, 40, 0.05, 2.0
#: a path's first leg gives the first window's heading once it is this long (m)
_LEG = 0.2
#: an imputed value's correction fades out over this many free frames either side (also each window's overlap)
_TAPER = SEAM_FADE = 10
#: a run of fixed values is continued at its last velocity up to this many normalised units a frame; a larger step
#: between its last two frames is the representation wrapping (an axis-angle passing pi), not motion
_CONTINUE_MAX_SLOPE = 1.0
#: a heading correction tapers to 0 over this many frames either side
_HEADING_TAPER = 8


def _motion_tensor(motion: Motion | Tensor, what: str) -> tuple[Tensor, Tensor]:
    if isinstance(motion, Motion):
        data, present = motion.data.float(), motion.present
        assert present is not None
        if abs(motion.fps - FPS) > 1e-6:
            data = motion.resample(FPS).data.float()
        return data.cpu(), present.cpu()
    data = torch.as_tensor(motion, dtype=torch.float32).cpu()
    if data.ndim == 1:
        data = data[None]
    if data.ndim != 2 or data.shape[1] != FRAME_DIM:
        raise ConfigError(f"{what} must be (frames, {FRAME_DIM}) MC-Bench poses, got shape {tuple(data.shape)}")
    if not torch.isfinite(data).all():
        raise ConfigError(f"{what} has non-finite values")
    return data, torch.ones(FRAME_DIM, dtype=torch.bool)


def _dims(parts: Sequence[str], what: str) -> tuple[int, ...]:
    if not parts:
        return tuple(range(FRAME_DIM))
    try:
        return parts_dims(list(parts))
    except KeyError as exc:
        raise ConfigError(f"{what}: {exc.args[0]}") from None


# -- the constraint types -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Keyframes:
    """Poses ``(K, 322)`` (a :class:`Motion` or an array of raw frames) at output frames ``frames``.

    ``parts`` restricts them to body-part tokens / :data:`~motioncraft.motion.layout.PART_GROUPS` (default:
    the whole body, root position included). :meth:`from_motion` takes a motion file's own frames.
    """

    poses: Motion | Tensor
    frames: Sequence[int]
    parts: Sequence[str] = ()
    source: str | None = None

    kind = "keyframes"

    @classmethod
    def from_motion(
        cls,
        motion: Motion,
        frames: Sequence[int] | None = None,
        *,
        at: Sequence[int] | None = None,
        parts: Sequence[str] = (),
        source: str | None = None,
    ) -> Keyframes:
        """Frames ``frames`` of ``motion`` (default: all), each at the same frame of the output, or at the output
        frames ``at`` (one per chosen frame: a single pose file's frame 0 at frame 90 is ``[0], at=[90]``)."""
        data, _ = _motion_tensor(motion, "keyframe motion")
        chosen = list(range(data.shape[0])) if frames is None else [int(f) for f in frames]
        bad = [f for f in chosen if not 0 <= f < data.shape[0]]
        if bad:
            raise ConfigError(
                f"keyframe {bad[0]} is beyond the end of the keyframe motion ({data.shape[0]} frames)",
            )
        targets = chosen if at is None else [int(f) for f in at]
        if len(targets) != len(chosen):
            raise ConfigError(f"keyframes: {len(chosen)} source frames but {len(targets)} target frames ('at')")
        if any(f < 0 for f in targets):
            raise ConfigError(f"keyframes: target frames must be non-negative, got {targets}")
        return cls(Motion(data[chosen].contiguous()), tuple(targets), tuple(parts), source)

    def describe(self) -> dict[str, Any]:
        return {
            "type": self.kind,
            "frames": [int(f) for f in self.frames],
            "parts": list(self.parts) or ["all"],
            "source": self.source,
        }


@dataclass(frozen=True)
class Inbetween:
    """Start with clip ``start`` and end with clip ``end`` (whole bodies); the model generates what lies between."""

    start: Motion | Tensor
    end: Motion | Tensor
    source: tuple[str | None, str | None] = (None, None)

    kind = "inbetween"

    def describe(self) -> dict[str, Any]:
        a, _ = _motion_tensor(self.start, "in-betweening start clip")
        b, _ = _motion_tensor(self.end, "in-betweening end clip")
        return {
            "type": self.kind,
            "start_frames": a.shape[0],
            "end_frames": b.shape[0],
            "start": self.source[0],
            "end": self.source[1],
        }


@dataclass(frozen=True)
class KeepParts:
    """Body-part editing: keep ``parts`` of ``source`` on every frame and regenerate the rest."""

    source: Motion | Tensor
    parts: Sequence[str]
    path: str | None = None

    kind = "keep_parts"

    def describe(self) -> dict[str, Any]:
        return {"type": self.kind, "parts": list(self.parts), "source": self.path}


@dataclass(frozen=True)
class RootPath:
    """Ground-plane root positions ``points`` ``(K, 2)`` (x, z in metres) at output ``frames``;
    optional ``headings`` ``(K,)`` (radians about +Y from +Z, the layout's yaw)."""

    points: Tensor
    frames: Sequence[int]
    headings: Tensor | None = None
    source: str | None = None

    kind = "root_path"

    def describe(self) -> dict[str, Any]:
        return {
            "type": self.kind,
            "frames": [int(f) for f in self.frames],
            "heading": self.headings is not None,
            "source": self.source,
        }


@dataclass(frozen=True)
class JointTarget:
    """Joint ``joint`` (a SMPL-X joint name, :data:`~motioncraft.skeleton.kinematic_tree.JOINT_NAMES`) at
    world ``position`` (x, y, z metres, Y up) at ``seconds``."""

    joint: str
    seconds: float
    position: Sequence[float]

    kind = "joint_target"

    def describe(self) -> dict[str, Any]:
        return {
            "type": self.kind,
            "joint": self.joint,
            "seconds": float(self.seconds),
            "position": [float(v) for v in self.position],
        }


Constraint = Keyframes | Inbetween | KeepParts | RootPath | JointTarget
CONSTRAINT_TYPES = (Keyframes, Inbetween, KeepParts, RootPath, JointTarget)


def suggested_frames(constraints: Sequence[Constraint]) -> int | None:
    """A motion length the constraints imply when none is given: an edit source's length, else None."""
    lengths = [_motion_tensor(c.source, "edit source")[0].shape[0] for c in constraints if isinstance(c, KeepParts)]
    return max(lengths) if lengths else None


# -- the compiled plan ---------------------------------------------------------------------------------
@dataclass
class ConstraintPlan:
    """Every constraint over ``num_frames`` output frames, in world space (see the module docstring)."""

    num_frames: int
    values: Tensor  # (F, 322) raw world values
    mask: Tensor  # (F, 322) bool
    #: frame -> (x, z) world root position
    positions: dict[int, tuple[float, float]] = field(default_factory=dict)
    #: frame -> world heading (radians)
    headings: dict[int, float] = field(default_factory=dict)
    #: (frame, joint index, world xyz)
    joints: list[tuple[int, int, tuple[float, float, float]]] = field(default_factory=list)
    described: list[dict[str, Any]] = field(default_factory=list)
    constraints: tuple[Constraint, ...] = ()
    #: the largest change writing the fixed values back made to the decoded ones (float rounding only)
    written_back: float = 0.0

    def first_yaw(self) -> float:
        """The first window's heading: the earliest keyed root orientation's or path heading, else the direction
        of the path's first leg (the model walks forward along +Z in its own frame), else 0."""
        keyed = self.mask[:, _ORIENT].all(-1).nonzero()
        frames = [(int(keyed[0, 0]), float(heading(self.values[int(keyed[0, 0]), _ORIENT])))] if len(keyed) else []
        if self.headings:
            f = min(self.headings)
            frames.append((f, self.headings[f]))
        if frames:
            return min(frames)[1]
        points = [self.positions[f] for f in sorted(self.positions)]
        for x, z in points[1:]:
            dx, dz = x - points[0][0], z - points[0][1]
            if math.hypot(dx, dz) > _LEG:
                return math.atan2(dx, dz)
        return 0.0

    def _look_ahead(
        self, start: int, end: int, targets: dict[int, tuple[float, float]], anchor: Anchor
    ) -> tuple[float, float] | None:
        """A root position for a window's last frame when a constraint lies beyond the window: on the straight
        line from the window's last constrained position (else its first frame, at ``anchor``) to the next one.
        Without it a later window would have to reach the constraint from frames already fixed, in a jump."""
        hints = _hint_positions(self)
        after = [f for f in hints if f >= end]
        if end >= self.num_frames or not after:
            return None
        f_next = min(after)
        if targets:
            f_last, p_last = start + max(targets), targets[max(targets)]
        else:
            f_last, p_last = start, (float(anchor.origin[0, 0]), float(anchor.origin[0, 2]))
        w = (end - 1 - f_last) / max(f_next - f_last, 1)
        p_next = hints[f_next]
        return (p_last[0] + w * (p_next[0] - p_last[0]), p_last[1] + w * (p_next[1] - p_last[1]))

    def window(
        self,
        start: int,
        length: int,
        known: int,
        anchor: Anchor | None,
        model: Any,
        present: Tensor,
        overlap: Tensor | None,
    ) -> WindowConstraint:
        """This plan over output frames ``[start, start + length)`` whose first ``known`` come from ``overlap``.

        ``anchor`` is the window's frame (None: the first window, placed by the constraints themselves).
        """
        device = present.device
        end = start + length
        raw = self.values[start:end].to(device).clone()
        mask = self.mask[start:end].to(device).clone()
        mask[:known] = False  # earlier windows decided these (and honoured what the plan asks of them)
        if known and overlap is not None:
            raw[:known] = overlap
            mask[:known] = True
        floating = anchor is None
        if anchor is None:
            anchor = Anchor(torch.zeros(1, 3, device=device), torch.full((1,), self.first_yaw(), device=device))
        targets = {f - start: p for f, p in self.positions.items() if start + known <= f < end}
        ref: int | None = min(targets) if floating and targets else None
        ahead = self._look_ahead(start, end, targets, anchor)
        if ahead is not None and length - 1 not in targets and length - 1 >= known:
            targets[length - 1] = ahead
        steps = getattr(getattr(model, "representation", None), "root", "velocity") == "velocity"
        if not steps:
            # absolute root (the paper's model space): a position is a value of its own frame, imputed like any other
            for f, (x, z) in targets.items():
                raw[f, _TX], raw[f, _TZ] = x, z
                mask[f, _TX] = mask[f, _TZ] = True
            targets, ref = {}, None
        floating = ref is not None
        mask &= present.to(device)
        values, _ = model.encode_motion(raw[None], present, anchor)
        model_mask = mask.clone()
        if steps:  # a step is known only where the positions on both sides of it are
            for dim in (_TX, _TZ):
                model_mask[1:, dim] = mask[1:, dim] & mask[:-1, dim]
                model_mask[0, dim] = False
        origin = anchor.origin[0]
        yaw = float(anchor.yaw[0])
        local = {}
        for f, (x, z) in targets.items():
            p = torch.tensor([x, 0.0, z], device=device) - (origin if not floating else 0.0)
            local[f] = rotate_vectors_about_up(p, torch.tensor(-yaw, device=device))[[0, 2]]
        headings = {f - start: h - yaw for f, h in self.headings.items() if start + known <= f < end}
        joints = [(f - start, j, p) for f, j, p in self.joints if start + known <= f < end]
        return WindowConstraint(
            model=model,
            known=values[0],
            mask=model_mask,
            anchor=anchor,
            free=~model_mask & present.to(device),
            targets=local,
            ref=ref,
            ref_world=self.positions.get(start + ref) if ref is not None else None,
            headings=headings,
            joints=joints,
            start=start,
            raw=raw,
            raw_mask=mask,
            known_frames=known,
            plan=self,
        )


def _hint_positions(plan: ConstraintPlan) -> dict[int, tuple[float, float]]:
    """Where the root should be heading: its constrained positions, and a joint target's ground-plane point."""
    hints = {f: (p[0], p[2]) for f, _, p in plan.joints}
    hints.update(plan.positions)
    return hints


def compile_constraints(constraints: Sequence[Constraint], num_frames: int) -> ConstraintPlan:
    """Check ``constraints`` against a motion of ``num_frames`` frames and merge them into one plan.

    A frame beyond the motion's end, an unknown part or joint, a path with non-finite values and two
    constraints that set one value (or one joint, or one root position) differently are :class:`ConfigError`.
    """
    values = torch.zeros(num_frames, FRAME_DIM)
    mask = torch.zeros(num_frames, FRAME_DIM, dtype=torch.bool)
    plan = ConstraintPlan(num_frames, values, mask, constraints=tuple(constraints))
    owners: list[str] = []
    owner = torch.full((num_frames, FRAME_DIM), -1, dtype=torch.long)  # which constraint set each value

    def owner_of(f: int, d: int) -> str:
        k = int(owner[f, d])
        return owners[k] if k >= 0 else "another constraint"

    def put(frames: Sequence[int], data: Tensor, dims: tuple[int, ...], present: Tensor, what: str) -> None:
        dims_t = torch.tensor([d for d in dims if bool(present[d])], dtype=torch.long)
        owners.append(what)
        for row, f in enumerate(frames):
            if not 0 <= f < num_frames:
                raise ConfigError(
                    f"{what}: frame {f} ({f / FPS:.2f} s) is beyond the end of the motion "
                    f"({num_frames} frames, {num_frames / FPS:.2f} s)"
                )
            new = data[row, dims_t]
            clash = mask[f, dims_t] & ((new - values[f, dims_t]).abs() > _AGREE)
            if bool(clash.any()):
                other = owner_of(f, int(dims_t[clash.nonzero()[0, 0]]))
                raise ConfigError(f"contradictory constraints on frame {f}: {what} and {other} set different values")
            values[f, dims_t] = new
            mask[f, dims_t] = True
            owner[f, dims_t] = len(owners) - 1

    for c in constraints:
        if isinstance(c, Keyframes):
            data, present = _motion_tensor(c.poses, "keyframes")
            if data.shape[0] != len(c.frames):
                raise ConfigError(f"keyframes: {data.shape[0]} poses for {len(c.frames)} frames")
            put([int(f) for f in c.frames], data, _dims(c.parts, "keyframes"), present, "a keyframe")
        elif isinstance(c, Inbetween):
            a, pa = _motion_tensor(c.start, "in-betweening start clip")
            b, pb = _motion_tensor(c.end, "in-betweening end clip")
            if a.shape[0] + b.shape[0] >= num_frames:
                raise ConfigError(
                    f"in-betweening: the start ({a.shape[0]}) and end ({b.shape[0]}) clips leave no frame to generate "
                    f"in a {num_frames}-frame motion; ask for more seconds"
                )
            every = tuple(range(FRAME_DIM))
            put(list(range(a.shape[0])), a, every, pa, "the in-betweening start clip")
            put(list(range(num_frames - b.shape[0], num_frames)), b, every, pb, "the in-betweening end clip")
        elif isinstance(c, KeepParts):
            data, present = _motion_tensor(c.source, "edit source")
            if data.shape[0] < num_frames:
                raise ConfigError(
                    f"edit: the source motion has {data.shape[0]} frames but {num_frames} were asked for; "
                    "generate at most the source's length"
                )
            if not c.parts:
                raise ConfigError("edit: name the parts to keep (e.g. lower_body)")
            put(list(range(num_frames)), data[:num_frames], _dims(c.parts, "edit"), present, "the edit source")
        elif isinstance(c, RootPath):
            points = torch.as_tensor(c.points, dtype=torch.float32)
            if points.ndim != 2 or points.shape[1] != 2 or points.shape[0] != len(c.frames):
                raise ConfigError(f"root path: expected one (x, z) point per frame, got shape {tuple(points.shape)}")
            if not torch.isfinite(points).all() or (
                c.headings is not None and not torch.isfinite(torch.as_tensor(c.headings)).all()
            ):
                raise ConfigError("root path has non-finite values")
            for row, f in enumerate(c.frames):
                f = int(f)
                if not 0 <= f < num_frames:
                    raise ConfigError(
                        f"root path: frame {f} ({f / FPS:.2f} s) is beyond the end of the motion ({num_frames} frames)"
                    )
                xz = (float(points[row, 0]), float(points[row, 1]))
                _agree_position(plan, f, xz, "the root path")
                plan.positions[f] = xz
                if c.headings is not None:
                    plan.headings[f] = float(torch.as_tensor(c.headings)[row])
        elif isinstance(c, JointTarget):
            if c.joint not in JOINT_INDEX or JOINT_INDEX[c.joint] in UNSTORED_JOINTS:
                names = [n for i, n in enumerate(JOINT_NAMES) if i not in UNSTORED_JOINTS]
                raise ConfigError(f"unknown joint {c.joint!r}; expected one of {', '.join(names)}")
            pos = tuple(float(v) for v in c.position)
            if len(pos) != 3 or not all(math.isfinite(v) for v in pos):
                raise ConfigError(f"joint target for {c.joint} must be three finite numbers x,y,z, got {c.position}")
            f = round(float(c.seconds) * FPS)
            if not (math.isfinite(float(c.seconds)) and 0 <= f < num_frames):
                raise ConfigError(
                    f"joint target {c.joint}@{c.seconds}: beyond the end of the motion ({num_frames / FPS:.2f} s)"
                )
            for g, j, p in plan.joints:
                if (
                    g == f
                    and j == JOINT_INDEX[c.joint]
                    and max(abs(a - b) for a, b in zip(p, pos, strict=True)) > _AGREE
                ):
                    raise ConfigError(f"contradictory constraints on frame {f}: two targets for {c.joint}")
            plan.joints.append((f, JOINT_INDEX[c.joint], pos))
        else:
            raise ConfigError(f"not a constraint: {c!r}")
        plan.described.append(c.describe())
    # the body shape is one per motion: keyed betas that all agree hold on every frame (files store one shape)
    betas = list(range(SLICES["betas"].start, SLICES["betas"].stop))
    shaped = mask[:, betas].all(-1)
    if bool(shaped.any()):
        first = values[int(shaped.nonzero()[0, 0]), betas]
        if bool(((values[shaped][:, betas] - first).abs() <= _AGREE).all()):
            values[:, betas] = first
            mask[:, betas] = True
    # keyed root x/z (whole-body keyframes, clips, a kept trajectory) are positions too
    keyed = (mask[:, _TX] & mask[:, _TZ]).nonzero()[:, 0].tolist()
    for f in keyed:
        xz = (float(values[f, _TX]), float(values[f, _TZ]))
        _agree_position(plan, f, xz, owner_of(f, _TX))
        plan.positions[f] = xz
    _check_joint_targets(plan)
    return plan


def _agree_position(plan: ConstraintPlan, f: int, xz: tuple[float, float], what: str) -> None:
    old = plan.positions.get(f)
    if old is not None and max(abs(old[0] - xz[0]), abs(old[1] - xz[1])) > _AGREE:
        raise ConfigError(f"contradictory constraints on frame {f}: {what} puts the root elsewhere")


def _check_joint_targets(plan: ConstraintPlan) -> None:
    from motioncraft.skeleton.fk import joint_positions

    for f, j, pos in plan.joints:
        if bool(plan.mask[f].all()):
            at = joint_positions(plan.values[f][None])[0, j]
            if float((at - torch.tensor(pos)).norm()) > _AGREE_JOINT:
                raise ConfigError(
                    f"contradictory constraints on frame {f}: a keyframe fixes {JOINT_NAMES[j]} elsewhere than its target"
                )


# -- one window ----------------------------------------------------------------------------------------
@dataclass
class WindowConstraint:
    """A plan over one sampling window, in that window's model frame; call it on every ``x_0`` prediction."""

    model: Any
    known: Tensor  # (L, 322) model values
    mask: Tensor  # (L, 322) bool: imputed values
    anchor: Anchor
    free: Tensor  # (L, 322) bool: values correction may change
    targets: dict[int, Tensor]  # window frame -> local (x, z)
    ref: int | None  # first window without a fixed origin: the frame whose world position places it
    ref_world: tuple[float, float] | None
    headings: dict[int, float]
    joints: list[tuple[int, int, tuple[float, float, float]]]
    start: int
    raw: Tensor
    raw_mask: Tensor
    known_frames: int
    plan: ConstraintPlan

    @property
    def active(self) -> bool:
        return bool(self.mask.any()) or bool(self.targets) or bool(self.headings) or bool(self.joints)

    def correct(self, x0: Tensor, row: int, length: int, index: int = 1) -> Tensor:
        """``x0`` ``(L', 322)`` of one batch row (``length`` real frames) with every constraint applied."""
        n = min(length, self.known.shape[0])
        out = x0.clone()
        out[:n] = torch.where(self.mask[:n], self.known[:n].to(x0.dtype), x0[:n])
        if bool(self.mask[:n].any()):
            out[:n] = out[:n] + self._taper(x0[:n])
        if self.joints:
            out[:n] = self._guide(out[:n], _GUIDE_FINAL_ITERS if index == 0 else _GUIDE_ITERS)
        if self.headings:
            out[:n] = self._turn(out[:n])
        if self.targets:
            out[:n] = self._project(out[:n])
        return out

    # imputed values: carry their correction (known - predicted) into the free frames nearby (fade_residual)
    def _taper(self, x0: Tensor) -> Tensor:
        n = x0.shape[0]
        return fade_residual(x0, self.known[:n], self.mask[:n]) * self.free[:n]

    # ground-plane positions: spread each segment's missing displacement over its free steps
    def _project(self, x: Tensor) -> Tensor:
        std = self.model.std
        mean = self.model.mean
        steps = x[:, [_TX, _TZ]] * std[[_TX, _TZ]] + mean[[_TX, _TZ]]
        steps = steps.clone()
        steps[0] = 0.0
        free = self.free[: x.shape[0]][:, [_TX, _TZ]].clone()
        free[0] = False
        frames = sorted(f for f in self.targets if f < x.shape[0])
        bounds = ([] if self.ref is not None else [(0, torch.zeros(2, device=x.device))]) + [
            (f, self.targets[f].to(x.dtype)) for f in frames
        ]
        for (a, pa), (b, pb) in zip(bounds, bounds[1:], strict=False):
            seg_free = free[a + 1 : b + 1]
            count = seg_free.sum(0)
            missing = (pb - pa) - steps[a + 1 : b + 1].sum(0)
            delta = torch.where(count > 0, missing / count.clamp_min(1), torch.zeros_like(missing))
            steps[a + 1 : b + 1] += seg_free * delta
        out = x.clone()
        values = (steps - mean[[_TX, _TZ]]) / std[[_TX, _TZ]]
        out[1:, _TX] = torch.where(self.free[1 : x.shape[0], _TX], values[1:, 0], x[1:, _TX])
        out[1:, _TZ] = torch.where(self.free[1 : x.shape[0], _TZ], values[1:, 1], x[1:, _TZ])
        return out

    # headings: turn the root about the vertical axis, tapered to the neighbouring frames
    def _turn(self, x: Tensor) -> Tensor:
        std, mean = self.model.std[_ORIENT], self.model.mean[_ORIENT]
        orient = x[:, _ORIENT] * std + mean
        frames = torch.arange(x.shape[0], device=x.device, dtype=x.dtype)
        for f, target in sorted(self.headings.items()):
            if f >= x.shape[0]:
                continue
            diff = torch.remainder(torch.tensor(target, device=x.device) - heading(orient[f]) + math.pi, 2 * math.pi)
            diff = diff - math.pi
            weight = (1.0 - (frames - f).abs() / (_HEADING_TAPER + 1)).clamp_min(0)
            orient = rotate_about_up(orient, diff * weight)
        out = x.clone()
        free = self.free[: x.shape[0], _ORIENT]
        out[:, _ORIENT] = torch.where(free, (orient - mean) / std, x[:, _ORIENT])
        return out

    def world(self, x: Tensor) -> Tensor:
        """Raw world frames of model values ``x`` ``(L, 322)`` (differentiable)."""
        raw = self.model.decode_motion(x[None], self.anchor)[0]
        if self.ref is not None and self.ref_world is not None:
            shift = torch.stack(
                [
                    self.ref_world[0] - raw[self.ref, _TX],
                    torch.zeros((), device=x.device),
                    self.ref_world[1] - raw[self.ref, _TZ],
                ]
            )
            raw = raw.clone()
            raw[:, SLICES["trans"]] = raw[:, SLICES["trans"]] + shift
        return raw

    # joint targets: gradient steps on x0 through decode + forward kinematics, smoothed in time
    def _guide(self, x: Tensor, iterations: int) -> Tensor:
        from motioncraft.skeleton.fk import joint_positions

        frames = torch.tensor([f for f, _, _ in self.joints], device=x.device)
        joints = torch.tensor([j for _, j, _ in self.joints], device=x.device)
        goal = torch.tensor([p for _, _, p in self.joints], device=x.device, dtype=torch.float32)
        keep = frames < x.shape[0]
        if not bool(keep.any()):
            return x
        frames, joints, goal = frames[keep], joints[keep], goal[keep]
        radius = int(3 * _GUIDE_SIGMA)
        kernel = torch.exp(-0.5 * (torch.arange(-radius, radius + 1, device=x.device) / _GUIDE_SIGMA) ** 2)
        free = self.free[: x.shape[0]].to(x.dtype)
        base = x.detach().float()
        z = torch.zeros_like(base, requires_grad=True)
        optimizer = torch.optim.Adam([z], lr=_GUIDE_LR)
        with torch.enable_grad(), torch.autocast(x.device.type, enabled=False):
            for _ in range(iterations):
                delta = torch.nn.functional.conv1d(z.T[:, None], kernel[None, None], padding=radius)[:, 0].T * free
                moved = base + delta
                raw = self.world(self._project(moved) if self.targets else moved)  # the path holds
                at = joint_positions(raw[frames])[torch.arange(len(frames)), joints]
                loss = (at - goal).square().sum()
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
            delta = torch.nn.functional.conv1d(z.T[:, None], kernel[None, None], padding=radius)[:, 0].T * free
        return (base + delta.detach()).to(x.dtype)

    def finish(self, raw: Tensor) -> Tensor:
        """Decoded raw frames ``(L, 322)`` of this window (decoded at its anchor) -> placed and with every fixed
        value written back exactly."""
        out = raw.clone()
        if self.ref is not None and self.ref_world is not None:
            out[:, _TX] += self.ref_world[0] - out[self.ref, _TX]
            out[:, _TZ] += self.ref_world[1] - out[self.ref, _TZ]
        n = min(out.shape[0], self.raw.shape[0])
        new = self.raw_mask[:n].clone()
        new[: self.known_frames] = False
        if bool(new.any()):
            change = float((self.raw[:n] - out[:n]).abs()[new].max())
            self.plan.written_back = max(self.plan.written_back, change)
        out[:n] = torch.where(new, self.raw[:n], out[:n])
        return out


def fade_residual(x0: Tensor, known: Tensor, mask: Tensor, taper: int = _TAPER) -> Tensor:
    """The correction of the imputed values of one window ``(L, 322)`` carried into the free frames nearby with a
    weight falling from 1 to 0 over ``taper`` frames either side as a raised cosine (add it where values are free).

    Imputation alone leaves a jump where the fixed frames end: the network's frames next to them continue its own
    prediction of the fixed ones, not their values. Fading the difference in moves them with the fixed frames:

    * next to a run of fixed frames (a clip, the previous window's overlap) the free frames are pulled towards the
      run continued at its last velocity, so the seam keeps the run's velocity as well as its value;
    * next to a lone fixed frame (a keyframe) they are pulled towards the line through the key at the prediction's
      own velocity there (taken from the key's neighbours), so the motion passes through the key without a kink
      and a bump the network makes on the keyed frame itself is not carried out;
    * the raised cosine is flat at the key and where it reaches 0, so the fade itself adds no kink.

    Values known on every frame (a body shape) key no frame. Measured in benchmarks/RESULTS.md ("Constraint seams").
    """
    n = x0.shape[0]
    known = known.to(x0.dtype)
    frames = torch.arange(n, device=x0.device)
    keyed = (mask & ~mask.all(0)).any(-1)
    velocity = _velocity_without_the_frame(x0)
    big = n + taper + 1
    # nearest keyed frame on either side of every frame
    left = torch.where(keyed, frames, torch.full_like(frames, -big)).cummax(0).values
    right = torch.where(keyed, frames, torch.full_like(frames, 2 * big)).flip(0).cummin(0).values.flip(0)
    out = torch.zeros_like(x0)
    weights, corrections = [], []
    for side, inward in ((left, -1), (right, 1)):
        distance = (frames - side).abs()
        fraction = (distance.to(x0.dtype) / (taper + 1)).clamp(max=1.0)
        weights.append(0.5 * (1.0 + torch.cos(math.pi * fraction)) * ((side >= 0) & (side < n) & ~keyed))
        at = side.clamp(0, n - 1)
        before = (at + inward).clamp(0, n - 1)  # the keyed frame's neighbour on the far side from this frame
        slope = known[at] - known[before]
        run = mask[at] & mask[before] & (before != at)[:, None] & (slope.abs() <= _CONTINUE_MAX_SLOPE)
        continued = known[at] + slope * distance[:, None].to(x0.dtype)
        through_key = known[at] + velocity[at] * (frames - side).to(x0.dtype)[:, None]
        correction = torch.where(run, continued, through_key) - x0
        corrections.append(torch.where(mask[at], correction, torch.zeros_like(correction)))
    total = (weights[0] + weights[1]).clamp_min(1.0)  # between two close keyed frames: a blend of both
    for weight, correction in zip(weights, corrections, strict=True):
        out += (weight / total)[:, None] * correction
    return out


def _velocity_without_the_frame(x0: Tensor) -> Tensor:
    """Per-frame velocity ``(L, 322)`` of the prediction ``x0`` from each frame's neighbours only (central difference;
    one-sided from the next two at the first and last frame), so a keyed frame's own value does not enter it."""
    n = x0.shape[0]
    velocity = torch.zeros_like(x0)
    if n < 3:
        return velocity
    velocity[1:-1] = 0.5 * (x0[2:] - x0[:-2])
    velocity[0] = x0[2] - x0[1]
    velocity[-1] = x0[-2] - x0[-3]
    return velocity


class OverlapFade:
    """The sampler's :class:`~motioncraft.diffusion.sampling.Correction` for windows whose only constraint is the
    overlap with the previous window: the overlap imputed in every ``x_0`` prediction and its correction faded
    into the new frames (:func:`fade_residual`), so a seam is as smooth as the constrained windows' seams."""

    def __init__(self, known: Tensor, mask: Tensor, taper: int = _TAPER):
        self.known, self.mask, self.taper = known, mask.expand(known.shape), taper

    def __call__(self, x_t: Tensor, x0: Tensor, index: int) -> Tensor:
        out = x0.clone()
        for row in range(x0.shape[0]):
            out[row] = self.row(x0[row], row)
        return out

    def row(self, x0: Tensor, row: int) -> Tensor:
        """Row ``row``'s ``x_0`` ``(L, 322)`` corrected."""
        mask = self.mask[row]
        if not bool(mask.any()):
            return x0
        fade = fade_residual(x0.float(), self.known[row], mask, self.taper)
        return torch.where(mask, self.known[row].to(x0.dtype), x0 + (fade * ~mask).to(x0.dtype))


class BatchCorrection:
    """The sampler's :class:`~motioncraft.diffusion.sampling.Correction` for a batch of windows (None: no constraint;
    such a row gets ``overlap``'s correction when given)."""

    def __init__(
        self, rows: Sequence[WindowConstraint | None], lengths: Sequence[int], overlap: OverlapFade | None = None
    ):
        self.rows, self.lengths, self.overlap = list(rows), list(lengths), overlap

    def __call__(self, x_t: Tensor, x0: Tensor, index: int) -> Tensor:
        out = x0.clone()
        for row, (c, n) in enumerate(zip(self.rows, self.lengths, strict=True)):
            if c is not None and c.active:
                out[row] = c.correct(x0[row].float(), row, n, index).to(x0.dtype)
            elif c is None and self.overlap is not None:  # an unconstrained row: its overlap only
                out[row] = self.overlap.row(x0[row], row)
        return out


def part_names() -> tuple[str, ...]:
    """Every name ``parts`` accepts: the body-part tokens and the groups."""
    return (*PART_NAMES, *PART_GROUPS)
