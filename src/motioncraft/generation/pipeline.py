"""The user-facing generator: load a trained backbone plus any control branches, then ``generate``.

    mc = motioncraft.load("runs/t2m-tiny-synth/model", branches=["runs/s2g-synth/branch"])
    motion = mc.generate(text="a person waves", speech="talk.wav", seed=0, steps=50)
    motion.save("out.npz")

Long motions are generated window by window with outpainting (:mod:`.windows`); a prompt timeline
(``text=[...]`` with ``at=[...]`` seconds) gives one continuous motion that follows each prompt in turn.

Values the model's training data never had (its ``present`` mask: face shape always, face and jaw for
HumanML3D-only models) are pinned to the neutral value at every sampling step and written as the neutral
0, never as the network's untrained output. Text and control conditions are guided in the ``nested`` form
by default (:data:`DEFAULT_GUIDANCE_FORM`; ``guidance_form="independent"`` for the
compositional one, see :mod:`motioncraft.diffusion.guidance`).
"""

from __future__ import annotations

import contextlib
import json
import math
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any, cast

import torch
from torch import Tensor

from motioncraft.diffusion import ClassifierFreeGuidance, GaussianDiffusion
from motioncraft.diffusion.guidance import (
    DEFAULT_GUIDANCE_FORM,
    GUIDANCE_FORMS,
    Weight,
    guidance_terms,
    motioncraft_guidance_schedule,
)
from motioncraft.diffusion.samplers import (
    DEFAULT_SAMPLER,
    DEFAULT_STEPS,
    make_sampler,
    sampler_options,
    sampling_defaults,
)
from motioncraft.diffusion.sampling import Denoiser, PinnedDenoiser, Sampler
from motioncraft.errors import ConfigError, InputFileError
from motioncraft.generation.conditions import AudioInput, Condition, load_condition
from motioncraft.generation.constraints import (
    SEAM_FADE,
    BatchCorrection,
    Constraint,
    ConstraintPlan,
    OverlapFade,
    WindowConstraint,
    compile_constraints,
    suggested_frames,
)
from motioncraft.generation.timeline import Segment, build_timeline, frame_spans
from motioncraft.generation.windows import Window, plan_windows
from motioncraft.motion.layout import FPS, FRAME_DIM
from motioncraft.motion.motion import MetaValue, Motion
from motioncraft.motion.representation import Anchor

#: motion length for text alone when ``seconds`` is not given (HumanML3D clips average ~7 s)
DEFAULT_TEXT_SECONDS = 6.0
#: ``precision=`` names → autocast dtype (None: plain fp32)
PRECISIONS: Mapping[str, torch.dtype | None] = MappingProxyType({"fp32": None, "bf16": torch.bfloat16})
Progress = Callable[[int, int], None]


class MotionCraft:
    """A stage-1 model plus control branches, ready to generate on its device."""

    def __init__(
        self,
        model: Any,
        branches: Mapping[str, Any] | None = None,
        *,
        diffusion: GaussianDiffusion | None = None,
        sources: dict[str, Any] | None = None,
        windows: Mapping[str, int] | None = None,
        guidance: Mapping[str, float] | None = None,
        registry: Any = None,
        sampling: tuple[str, int] | None = None,
        sampler_options: Mapping[str, Any] | None = None,
        text_guidance_baked: bool = False,
        seam_fade: int = SEAM_FADE,
    ):
        from motioncraft.models.controlled import ControlledModel

        self.model = model.eval()
        self.branches = dict(branches or {})
        self.controlled = ControlledModel(self.model, self.branches).eval()
        self.diffusion = diffusion or GaussianDiffusion()
        self.sources = dict(sources or {})
        #: per-branch training window (frames) and default guidance weight
        self.branch_windows = dict(windows or {})
        self.branch_guidance = dict(guidance or {})
        #: the plugin registry conditions are extracted with (None: the installed plugins, discovered when needed)
        self.registry = registry
        #: ``(sampler, steps)`` when a call names neither: DDIM-50, or what a distilled model records
        self.sampling = sampling or (DEFAULT_SAMPLER, DEFAULT_STEPS)
        #: keyword options of that default sampler (a distilled model's consistency options), used
        #: whenever a call samples with it
        self.sampler_options = dict(sampler_options or {})
        #: a distilled backbone learnt the teacher's guided text prediction: its text weight defaults to 1 (no null
        #: pass) instead of the ``1 + 6.5·t/T`` schedule
        self.text_guidance_baked = bool(text_guidance_baked)
        #: frames over which each window's overlap correction fades into its new frames (0: imputation alone)
        self.seam_fade = int(seam_fade)

    # -- construction ------------------------------------------------------------------
    @classmethod
    def load(
        cls,
        model: str | Path,
        branches: Sequence[str | Path] = (),
        *,
        device: str | torch.device | None = None,
        registry: Any = None,
    ) -> MotionCraft:
        """A bundle folder from ``motioncraft fit`` (``.../model``) and branch folders (``.../branch``).

        Each may also be a Hugging Face Hub id ``org/name[@revision]`` (see :mod:`motioncraft.checkpoints.hub`).
        ``registry`` (a :class:`~motioncraft.plugins.registry.Registry`) defaults to the installed plugins,
        discovered once here; the pipeline keeps it for extracting its conditions.
        """
        from motioncraft.checkpoints import load_model, read_bundle_config
        from motioncraft.checkpoints.branch import load_branch, read_branch_config
        from motioncraft.checkpoints.hub import resolve_folder
        from motioncraft.plugins.registry import Registry

        model = resolve_folder(model, what="model")
        branches = [resolve_folder(b, what="branch") for b in branches]

        device = torch.device(device) if device is not None else _default_device()
        folder, config = read_bundle_config(model)
        base = load_model(folder, device="cpu")
        registry = Registry.discover() if registry is None else registry
        loaded: dict[str, Any] = {}
        branch_sources, windows, guidance = {}, {}, {}
        record = config.get("distilled")
        distilled: dict[str, Any] = record if isinstance(record, dict) else {}
        compatible = tuple(str(i) for i in distilled.get("compatible_backbone_ids", ()))
        for path in branches:
            branch = load_branch(path, base, registry=registry, compatible_backbone_ids=compatible)
            name = branch.modality
            if name in loaded:
                raise ConfigError(f"two branches for modality {name!r} were given", path=path)
            branch_folder, branch_config = read_branch_config(path)
            loaded[name] = branch
            window = branch_config.get("config", {}).get("run", {}).get("window")
            if window:
                windows[name] = int(window)
            guidance[name] = float(registry.get(name).branch.guidance)
            branch_sources[name] = {"path": str(branch_folder), "plugin": branch_config.get("plugin")}
        diffusion = GaussianDiffusion(**config.get("diffusion", {}))
        sources = {"model": str(folder), "backbone_id": config.get("backbone_id"), "branches": branch_sources}
        pipeline = cls(
            base,
            loaded,
            diffusion=diffusion,
            sources=sources,
            windows=windows,
            guidance=guidance,
            registry=registry,
            sampling=sampling_defaults(config),
            sampler_options=sampler_options(config),
            text_guidance_baked=bool(distilled),
        )
        return pipeline.to(device)

    def to(self, device: str | torch.device) -> MotionCraft:
        self.controlled.to(device)
        return self

    @property
    def device(self) -> torch.device:
        return self.model.mean.device

    @property
    def max_frames(self) -> int:
        return int(self.model.backbone.config.max_frames)

    # -- generation ----------------------------------------------------------------------
    def generate(
        self,
        text: str | Sequence[str] | None = None,
        *,
        speech: AudioInput | None = None,
        music: AudioInput | None = None,
        conditions: Mapping[str, AudioInput | Condition] | None = None,
        seconds: float | None = None,
        at: Sequence[float] | None = None,
        seed: int = 0,
        steps: int | None = None,
        sampler: str | None = None,
        guidance: Mapping[str, float] | float | None = None,
        guidance_form: str | None = None,
        scales: Mapping[str, float] | None = None,
        window: int | None = None,
        overlap: int | None = None,
        precision: str = "fp32",
        progress: Progress | None = None,
        cleanup: str | Sequence[str] | None = None,
        constraints: Sequence[Constraint] | None = None,
    ) -> Motion:
        """One motion from any mix of text (or a prompt timeline), speech, music and other modalities.

        ``conditions`` passes inputs of any installed modality by name (``{"grip": "force.npy"}``);
        ``speech=``/``music=`` are shorthands for the two shipped ones.

        ``seconds`` defaults to the longest audio's duration, else :data:`DEFAULT_TEXT_SECONDS`.
        ``guidance`` maps condition names (``text``, ``speech``, ``music``) to weights; a single number
        sets the text weight; missing ones use the defaults (text: the authors' ``1 + 6.5·t/T`` for the
        model's ``T`` diffusion steps; a branch: its plugin's default). ``guidance_form`` combines several
        conditions ``"nested"`` (text, then text with each control: the default, :data:`DEFAULT_GUIDANCE_FORM`)
        or ``"independent"`` (each against the null). ``scales`` are the branches' residual scales (default 1).
        ``sampler``/``steps`` default to the model's: the authors' DDIM-50
        (:data:`~motioncraft.diffusion.samplers.DEFAULT_SAMPLER`, ``DEFAULT_STEPS``), or for a distilled backbone the
        consistency sampler and step count its bundle records; ``steps`` alone keeps the default sampler, a sampler
        alone gets its own default steps. ``sampler="dpmpp"`` reaches the same ODE solution in fewer steps
        (benchmarks/RESULTS.md).
        A timeline prompt that would get no frame (its start within half a frame of the next start or of
        the end) is a :class:`ConfigError`.
        ``precision="bf16"`` runs the denoiser under bfloat16 autocast (faster on GPUs and CPUs with bf16
        units; slower on CPUs without them).
        ``cleanup`` post-processes the sampled motion (:mod:`motioncraft.motion.cleanup`; a name, comma-separated
        names or a list, run in :data:`~motioncraft.motion.cleanup.CLEANUPS` order and recorded as
        ``meta["cleanup"]``): ``"floor"`` moves the whole body up or down so its soles stand on the floor,
        ``"feet"`` removes foot sliding by leg IK (:func:`motioncraft.cleanup_feet`). Both run after the
        constraints, so ``floor`` may move a constrained root height and ``feet`` the legs of a kept ``lower_body``.
        ``constraints`` (:mod:`motioncraft.generation.constraints`: keyframes, in-betweening, kept body parts,
        root paths, joint targets) are honoured in every window; with an edit source and no ``seconds`` or
        audio, the motion is as long as the source. The output's ``meta["constraints"]`` records them.
        """
        _check_cleanup(cleanup)
        sampler, steps = self.resolve_sampling(sampler, steps)
        texts: list[str | None] = [text] if isinstance(text, str) or text is None else list(text)
        given: dict[str, AudioInput | Condition | None] = {"speech": speech, "music": music}
        for name, value in (conditions or {}).items():
            if given.get(name) is not None:
                raise ConfigError(f"{name} is given twice (as {name}= and in conditions=)")
            given[name] = value
        conditions = self._load_conditions(given)
        if seconds is None and not conditions and constraints:
            implied = suggested_frames(constraints)
            seconds = None if implied is None else implied / FPS
        seconds = self._duration(seconds, conditions)
        segments = build_timeline(texts, None if at is None else [float(a) for a in at], seconds)
        num_frames = max(1, round(seconds * FPS))
        plan = compile_constraints(constraints, num_frames) if constraints else None
        form = self._guidance_form(guidance_form)
        x = self._sample_long(
            [segments],
            [num_frames],
            conditions,
            seed=seed,
            steps=steps,
            sampler=sampler,
            guidance=guidance,
            guidance_form=form,
            scales=scales,
            window=window,
            overlap=overlap,
            precision=precision,
            progress=progress,
            constraint_plans=[plan],
        )[0]
        motion = self._to_motion(
            x, segments, conditions, seed=seed, steps=steps, sampler=sampler, precision=precision, guidance_form=form
        )
        if plan is not None:
            _record_constraints(motion, plan)
        return _cleaned(motion, cleanup)

    def generate_batch(
        self,
        prompts: Sequence[str | None],
        *,
        seconds: float | Sequence[float] = DEFAULT_TEXT_SECONDS,
        seed: int = 0,
        steps: int | None = None,
        sampler: str | None = None,
        guidance: Mapping[str, float] | float | None = None,
        guidance_form: str | None = None,
        window: int | None = None,
        overlap: int | None = None,
        precision: str = "fp32",
        progress: Progress | None = None,
        cleanup: str | Sequence[str] | None = None,
        constraints: Sequence[Sequence[Constraint] | None] | None = None,
    ) -> list[Motion]:
        """Many text prompts in one batched run (padded to the longest; each keeps its own length).

        ``cleanup`` as in :meth:`generate`, applied to each motion. ``constraints`` gives each prompt its own
        list of constraints (or ``None``), as :meth:`generate`'s ``constraints``; each motion's
        ``meta["constraints"]`` records its own.
        """
        _check_cleanup(cleanup)
        sampler, steps = self.resolve_sampling(sampler, steps)
        if not prompts:
            raise ConfigError("no prompts to generate")
        lengths = [float(seconds)] * len(prompts) if isinstance(seconds, int | float) else [float(s) for s in seconds]
        if len(lengths) != len(prompts):
            raise ConfigError(f"got {len(lengths)} durations for {len(prompts)} prompts")
        timelines = [build_timeline([p], None, s) for p, s in zip(prompts, lengths, strict=True)]
        frames = [max(1, round(s * FPS)) for s in lengths]
        given = [None] * len(prompts) if constraints is None else list(constraints)
        if len(given) != len(prompts):
            raise ConfigError(f"got {len(given)} constraint lists for {len(prompts)} prompts")
        plans = [compile_constraints(c, n) if c else None for c, n in zip(given, frames, strict=True)]
        form = self._guidance_form(guidance_form)
        xs = self._sample_long(
            timelines,
            frames,
            {},
            seed=seed,
            steps=steps,
            sampler=sampler,
            guidance=guidance,
            guidance_form=form,
            scales=None,
            window=window,
            overlap=overlap,
            precision=precision,
            progress=progress,
            constraint_plans=plans,
        )
        motions = []
        for i, (x, tl, plan) in enumerate(zip(xs, timelines, plans, strict=True)):
            motion = self._to_motion(
                x, tl, {}, seed=seed, steps=steps, sampler=sampler, precision=precision, index=i, guidance_form=form
            )
            if plan is not None:
                _record_constraints(motion, plan)
            motions.append(_cleaned(motion, cleanup))
        return motions

    def stream(
        self,
        audio_chunks: Iterable[Any],
        *,
        sample_rate: int,
        modality: str | None = None,
        text: str | None = None,
        seed: int = 0,
        steps: int | None = None,
        sampler: str | None = None,
        guidance: Mapping[str, float] | float | None = None,
        guidance_form: str | None = None,
        scales: Mapping[str, float] | None = None,
        window: int | None = None,
        hop: int | None = None,
        overlap: int | None = None,
        lookahead: str = "wait",
        first: str = "hop",
        precision: str = "fp32",
    ) -> Iterator[Motion]:
        """Motion chunks that follow live audio: ``audio_chunks`` are mono sample arrays of any size.

        ``modality`` is the loaded branch the audio drives (default: the one loaded branch whose plugin can
        stream).

        Each window adds ``hop`` new frames (default ``window - window // 4``, as ``generate``; ``overlap`` may
        be given instead): a smaller hop gives lower latency and more windows to sample per second.
        ``lookahead="pad"`` samples a window as soon as the audio spans it, with the last frames' features
        computed as at the signal's end; ``"wait"`` waits for their look-ahead. The first window is ``hop``
        frames (``first="hop"``) or a full window (``"window"``: the chunks joined equal ``generate``'s motion
        for the same features and seed). See
        :mod:`motioncraft.generation.streaming` (and :class:`~motioncraft.generation.streaming.MotionStream`
        for a push-style stream).
        """
        from motioncraft.generation.streaming import MotionStream

        stream = MotionStream(
            self,
            sample_rate=sample_rate,
            modality=modality,
            text=text,
            seed=seed,
            steps=steps,
            sampler=sampler,
            guidance=guidance,
            guidance_form=guidance_form,
            scales=scales,
            window=window,
            hop=hop,
            overlap=overlap,
            lookahead=lookahead,
            first=first,
            precision=precision,
        )
        stream.warm_up()  # the first window's one-off costs now, not queued behind the first audio
        return stream.run(audio_chunks)

    # -- internals -------------------------------------------------------------------------
    def _load_conditions(self, given: dict[str, AudioInput | Condition | None]) -> dict[str, Condition]:
        conditions = {}
        for name, value in given.items():
            if value is None:
                continue
            if name not in self.branches:
                have = ", ".join(self.branches) or "none"
                raise ConfigError(
                    f"{name} input given but no {name} branch is loaded (loaded branches: {have}); "
                    f"pass the branch trained with the {name} plugin (--branch …/branch)"
                )
            conditions[name] = load_condition(name, value, registry=self.registry)
        return conditions

    @staticmethod
    def _duration(seconds: float | None, conditions: dict[str, Condition]) -> float:
        audio = max((c.seconds for c in conditions.values()), default=None)
        if seconds is None:
            seconds = audio if audio is not None else DEFAULT_TEXT_SECONDS
        if not (isinstance(seconds, int | float) and math.isfinite(seconds) and seconds > 0):
            raise ConfigError(f"seconds must be a positive number, got {seconds!r}")
        for c in conditions.values():
            if abs(c.seconds - seconds) > 1.0 / FPS:
                what = (
                    "padded (the branch's condition is masked out past the audio's end)"
                    if c.seconds < seconds
                    else "cropped"
                )
                warnings.warn(
                    f"{c.modality} audio lasts {c.seconds:.2f} s but {seconds:.2f} s of motion were asked for: "
                    f"the condition is {what}",
                    stacklevel=3,
                )
        return float(seconds)

    def _window_size(self, window: int | None, conditions: dict[str, Condition]) -> int:
        if window is None:
            trained = [self.branch_windows[m] for m in conditions if m in self.branch_windows]
            window = min(trained) if trained else self.max_frames
        if not 2 <= window <= self.max_frames:
            raise ConfigError(f"window must be between 2 and the model's max_frames ({self.max_frames}), got {window}")
        return int(window)

    def _guidance(self, guidance: Mapping[str, float] | float | None, names: list[str]) -> dict[str, Weight]:
        if isinstance(guidance, int | float):
            guidance = {"text": float(guidance)}
        given = dict(guidance or {})
        unknown = sorted(set(given) - {"text", *self.branches})
        if unknown:
            known = ", ".join(["text", *self.branches])
            raise ConfigError(f"unknown guidance condition(s) {', '.join(unknown)}; this model has: {known}")
        weights: dict[str, Weight] = {}
        for name in names:
            if name in given:
                weights[name] = float(given[name])
            elif name == "text":
                weights[name] = (
                    1.0 if self.text_guidance_baked else motioncraft_guidance_schedule(self.diffusion.num_steps)
                )
            else:
                weights[name] = float(self.branch_guidance.get(name, 2.5))
        return weights

    @staticmethod
    def _guidance_form(form: str | None) -> str:
        form = DEFAULT_GUIDANCE_FORM if form is None else form
        if form not in GUIDANCE_FORMS:
            raise ConfigError(f"unknown guidance form {form!r}; expected one of {', '.join(GUIDANCE_FORMS)}")
        return form

    def _autocast(self, precision: str) -> Callable[[], Any]:
        if precision not in PRECISIONS:
            raise ConfigError(f"unknown precision {precision!r}; expected one of {', '.join(PRECISIONS)}")
        dtype = PRECISIONS[precision]
        if dtype is None:
            return contextlib.nullcontext
        return lambda: torch.autocast(self.device.type, dtype=dtype)

    def resolve_sampling(self, sampler: str | None, steps: int | None) -> tuple[str, int]:
        """``(sampler, steps)`` of a call: given values, else :attr:`sampling` (a sampler alone: its own default)."""
        default_sampler, default_steps = self.sampling
        if sampler is None:
            sampler = default_sampler
        if steps is None:
            steps = default_steps if sampler == default_sampler else DEFAULT_STEPS
        return sampler, steps

    def _sampler(self, sampler: str, steps: int) -> Sampler:
        options = self.sampler_options if sampler == self.sampling[0] else {}
        return make_sampler(sampler, self.diffusion, steps, **options)

    @torch.no_grad()
    def _sample_long(
        self,
        timelines: list[list[Segment]],
        frames: list[int],
        conditions: dict[str, Condition],
        *,
        seed: int,
        steps: int,
        sampler: str,
        guidance,
        guidance_form,
        scales,
        window,
        overlap,
        precision,
        progress,
        constraint_plans: list[ConstraintPlan | None] | None = None,
    ) -> list[Tensor]:
        """Raw samples ``(F_i, 322)`` for each timeline, window by window.

        Each window is sampled in the model's own frame: its known frames (the overlap with what came before)
        are encoded relative to the first of them, and the result is decoded back to where they stood; the
        first window starts at the ground-plane origin facing +Z, or where a timeline's ``constraint_plans``
        place it.
        """
        constraint_plans = constraint_plans or [None] * len(timelines)
        constrained = any(p is not None for p in constraint_plans)
        autocast = self._autocast(precision)
        size = self._window_size(window, conditions)
        overlap = size // 4 if overlap is None else int(overlap)
        plans = []
        for timeline, total in zip(timelines, frames, strict=True):
            # one span per prompt (a prompt without frames is refused), so Window.segment indexes the timeline
            plans.append(plan_windows(frame_spans(timeline, total, FPS), size, overlap))
        drive = self._sampler(sampler, steps)
        generator = torch.Generator(device=self.device).manual_seed(int(seed))
        outputs = [torch.zeros(total, FRAME_DIM, device=self.device) for total in frames]
        rounds = max(len(p) for p in plans)
        total_steps = rounds * drive.num_steps
        for r in range(rounds):
            active = [i for i, p in enumerate(plans) if r < len(p)]
            wins = [plans[i][r] for i in active]
            captions = [timelines[i][w.segment].text for i, w in zip(active, wins, strict=True)]
            length = max(w.length for w in wins)
            lengths = [w.length for w in wins]
            rows: list[WindowConstraint | None] = [None] * len(wins)
            if constrained:
                frame_mask = torch.zeros(len(wins), length, dtype=torch.bool, device=self.device)
                known = torch.zeros(len(wins), length, FRAME_DIM, device=self.device)
                known_mask = torch.zeros(len(wins), length, FRAME_DIM, dtype=torch.bool, device=self.device)
                anchors = Anchor.identity(len(wins), device=self.device)
                for row, (i, w) in enumerate(zip(active, wins, strict=True)):
                    frame_mask[row, : w.length] = True
                    plan = constraint_plans[i]
                    if plan is not None:
                        rows[row] = self._constrain_window(plan, w, outputs[i], anchors, row, known, known_mask)
                    elif w.known:
                        values, anchor = self.model.encode_motion(
                            outputs[i][None, w.start : w.start + w.known], self.model.present
                        )
                        known[row, : w.known] = values[0]
                        known_mask[row, : w.known] = True
                        anchors.origin[row], anchors.yaw[row] = anchor.origin[0], anchor.yaw[0]
            else:
                knowns = [outputs[i][w.start : w.start + w.known] for i, w in zip(active, wins, strict=True)]
                frame_mask, known, known_mask, anchors = self._window_inputs(lengths, knowns)
            conds = {m: self._window_features(c, wins, length) for m, c in conditions.items()}

            def step_progress(done: int, _total: int, base: int = r * drive.num_steps) -> None:
                if progress is not None:
                    progress(base + done, total_steps)

            x = self._sample_prepared(
                drive,
                generator,
                captions,
                (frame_mask, known, known_mask, anchors),
                conds,
                guidance=guidance,
                guidance_form=guidance_form,
                scales=scales,
                autocast=autocast,
                progress=step_progress,
                correct=(
                    BatchCorrection(
                        rows, lengths, OverlapFade(known, known_mask, self.seam_fade) if self.seam_fade else None
                    )
                    if any(rows)
                    else None
                ),
            )
            for row, (i, w) in enumerate(zip(active, wins, strict=True)):
                window_constraint = rows[row]
                placed = x[row, : w.length]
                if window_constraint is not None:
                    placed = window_constraint.finish(placed)
                outputs[i][w.start + w.known : w.end] = placed[w.known : w.length]
        return outputs

    @torch.no_grad()
    def _sample_windows(
        self,
        drive: Any,
        generator: torch.Generator,
        captions: list[str | None],
        lengths: list[int],
        knowns: list[Tensor],
        conds: dict[str, tuple[Tensor, Tensor]],
        *,
        guidance,
        guidance_form,
        scales,
        autocast,
        progress: Progress | None,
    ) -> Tensor:
        """One batch of windows, decoded to world space ``(B, max(lengths), 322)`` (one outpainting round).

        Row ``b`` is ``lengths[b]`` frames long and its first ``len(knowns[b])`` frames are fixed to
        ``knowns[b]`` (world-space frames from earlier windows): they are encoded relative to the first of
        them and the sample is decoded back to where they stood.
        """
        return self._sample_prepared(
            drive,
            generator,
            captions,
            self._window_inputs(lengths, knowns),
            conds,
            guidance=guidance,
            guidance_form=guidance_form,
            scales=scales,
            autocast=autocast,
            progress=progress,
        )

    def _window_inputs(self, lengths: list[int], knowns: list[Tensor]) -> tuple[Tensor, Tensor, Tensor, Anchor]:
        """Frame mask, known values and mask (model space) and anchors of windows whose known frames are ``knowns``."""
        length = max(lengths)
        frame_mask = torch.zeros(len(lengths), length, dtype=torch.bool, device=self.device)
        known = torch.zeros(len(lengths), length, FRAME_DIM, device=self.device)
        known_mask = torch.zeros(len(lengths), length, 1, dtype=torch.bool, device=self.device)
        anchors = Anchor.identity(len(lengths), device=self.device)
        for row, (count, frames) in enumerate(zip(lengths, knowns, strict=True)):
            frame_mask[row, :count] = True
            if frames.shape[0]:
                values, anchor = self.model.encode_motion(frames[None], self.model.present)
                known[row, : frames.shape[0]] = values[0]
                known_mask[row, : frames.shape[0]] = True
                anchors.origin[row], anchors.yaw[row] = anchor.origin[0], anchor.yaw[0]
        return frame_mask, known, known_mask, anchors

    @torch.no_grad()
    def _sample_prepared(
        self,
        drive: Any,
        generator: torch.Generator,
        captions: list[str | None],
        inputs: tuple[Tensor, Tensor, Tensor, Anchor],
        conds: dict[str, tuple[Tensor, Tensor]],
        *,
        guidance,
        guidance_form,
        scales,
        autocast,
        progress: Progress | None,
        correct: Any = None,
    ) -> Tensor:
        """Sample windows from their :meth:`_window_inputs` (or constrained ones) and decode them to world space."""
        frame_mask, known, known_mask, anchors = inputs
        denoiser = self._denoiser(captions, frame_mask, conds, guidance, guidance_form, scales)
        inpaint = (known, known_mask) if bool(known_mask.any()) else None
        if inpaint is not None and correct is None and self.seam_fade:
            correct = OverlapFade(known, known_mask, self.seam_fade)
        with autocast():
            x = drive.sample(
                denoiser,
                tuple(known.shape),
                generator=generator,
                inpaint=inpaint,
                device=self.device,
                progress=progress,
                correct=correct,
            ).float()
        return self.model.decode_motion(x, anchors)

    def _constrain_window(
        self, plan: ConstraintPlan, w: Window, output: Tensor, anchors: Anchor, row: int, known: Tensor, mask: Tensor
    ) -> WindowConstraint:
        """Fill row ``row`` of the window's known values, mask and anchor from ``plan`` (and the overlap)."""
        anchor = None
        overlap = None
        if w.known:
            overlap = output[w.start : w.start + w.known]
            _, anchor = self.model.encode_motion(overlap[None], self.model.present)
        constraint = plan.window(w.start, w.length, w.known, anchor, self.model, self.model.present, overlap)
        known[row, : w.length] = constraint.known
        mask[row, : w.length] = constraint.mask
        anchors.origin[row], anchors.yaw[row] = constraint.anchor.origin[0], constraint.anchor.yaw[0]
        return constraint

    def _window_features(self, condition: Condition, wins: list[Window], length: int) -> tuple[Tensor, Tensor]:
        pieces = [condition.window(w.start, w.start + length, FPS) for w in wins]
        count = max(p[0].shape[0] for p in pieces)
        feats = torch.zeros(len(wins), count, condition.features.shape[1])
        mask = torch.zeros(len(wins), count, dtype=torch.bool)
        for row, (f, m) in enumerate(pieces):
            feats[row, : f.shape[0]] = f
            mask[row, : m.shape[0]] = m
        return feats.to(self.device), mask.to(self.device)

    def _denoiser(
        self,
        captions: list[str | None],
        frame_mask: Tensor,
        conds: dict[str, tuple[Tensor, Tensor]],
        guidance,
        guidance_form: str,
        scales,
    ) -> PinnedDenoiser:
        has_text = any(c is not None for c in captions)
        text = self.model.encode_text(captions) if has_text else None
        conditioned = self.controlled.guided(text, conds, frame_mask, scales)
        names = (["text"] if has_text else []) + list(conds)  # nested guidance builds on the text
        denoiser: Callable[[Tensor, Tensor], Tensor]
        if names:
            denoiser = ClassifierFreeGuidance(
                conditioned, guidance_terms(self._guidance(guidance, names), guidance_form)
            )
        else:

            def unguided(x_t: Tensor, t: Tensor) -> Tensor:
                return conditioned(x_t, t, {})

            denoiser = unguided
        # values the training data never had: neutral (0 in the model's space) at every step; the samplers get
        # no model_kwargs here, so a denoiser of (x_t, t) alone serves
        return PinnedDenoiser(cast(Denoiser, denoiser), ~self.model.present)

    def _to_motion(
        self,
        x: Tensor,
        timeline: list[Segment],
        conditions: dict[str, Condition],
        *,
        seed: int,
        steps: int,
        sampler: str,
        precision: str = "fp32",
        index: int = 0,
        guidance_form: str = DEFAULT_GUIDANCE_FORM,
    ) -> Motion:
        data = x.float().cpu()
        if not torch.isfinite(data).all():
            raise InputFileError(
                "generation produced non-finite values; the model weights may be corrupt",
                path=self.sources.get("model"),
            )
        provenance = {
            "timeline": [{"at": s.start, "text": s.text} for s in timeline],
            "conditions": {m: c.source for m, c in conditions.items()},
            **self.sources,
        }
        meta: dict[str, MetaValue] = {
            "source": "motioncraft.generate",
            "seed": int(seed),
            "steps": int(steps),
            "sampler": sampler,
            "precision": precision,
            "guidance_form": guidance_form,
            "batch_index": int(index),
            "generation": json.dumps(provenance, sort_keys=True),
        }
        motion = Motion(data=data.contiguous(), fps=FPS, present=self.model.present.cpu().clone(), meta=meta)
        return motion.neutralized()  # never-present values: the neutral raw value, whatever the statistics


def _record_constraints(motion: Motion, plan: ConstraintPlan) -> None:
    motion.meta["constraints"] = json.dumps(plan.described, sort_keys=True)
    motion.meta["constraints_written_back"] = plan.written_back


def _check_cleanup(cleanup: str | Sequence[str] | None) -> None:
    from motioncraft.motion.cleanup import cleanup_names

    cleanup_names(cleanup)


def _cleaned(motion: Motion, cleanup: str | Sequence[str] | None) -> Motion:
    """``motion`` post-processed by ``cleanup`` (None: as sampled)."""
    from motioncraft.motion.cleanup import apply_cleanups

    return apply_cleanups(motion, cleanup)


def _default_device() -> torch.device:
    return torch.device("cuda") if torch.cuda.is_available() else torch.device("cpu")


def load(
    model: str | Path,
    branches: Sequence[str | Path] = (),
    *,
    device: str | torch.device | None = None,
    registry: Any = None,
) -> MotionCraft:
    """Load a trained backbone and any control branches (see :meth:`MotionCraft.load`)."""
    return MotionCraft.load(model, branches, device=device, registry=registry)
