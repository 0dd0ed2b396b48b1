"""The conformance suite every modality plugin should pass (``motioncraft.testing``).

Each check takes a :class:`~motioncraft.plugins.spec.ModalitySpec` and raises :class:`AssertionError` with a
message naming the modality and what is wrong:

* :func:`check_spec`: the spec validates like a discovered one, and every ref imports (``plugins doctor``),
  the encoder accepts the core's constructor contract, the dataset adapter the core's call, recipes parse;
* :func:`check_features`: ``spec.extract(sample)`` is a finite float32 ``(T, feature_dim)`` array with
  ``T ~= duration * feature_rate``, the same on a second call;
* :func:`check_encoder`: ``(B, T, D)[, mask][, num_frames] -> (B, F, out_dim)`` for several lengths, rows
  independent of each other, masked-out frames without influence, gradients reaching every parameter;
* :func:`check_zero_init`: a backbone with a new branch attached gives exactly the bare backbone's output, and
  the condition reaches the backbone once the zero-initialised layers move;
* :func:`check_training`: a few stage-2 steps on a tiny model and a tiny dataset of this modality's features
  (written with the core's :class:`~motioncraft.data.store.DatasetWriter`, windowed by the plugin's adapter):
  finite losses, the branch and its encoder train, the frozen base stays bit-identical;
* :func:`check_scoring`: what ``motioncraft eval --modality`` takes from the spec works: the task builds, the
  beat reader returns finite, sorted beat times inside the features' span (the same on a second call), every
  plugin metric updates on a batch of the tiny dataset and computes a finite figure.

:func:`run_conformance` runs them all and reports every failure at once; :class:`ConformanceSuite` is the
pytest form (subclass it in a plugin's tests). Everything runs on the CPU with tiny tensors and draws from
a local random state, so the global random generators are left as they were.
"""

from __future__ import annotations

import inspect
import math
import tempfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from motioncraft.plugins.registry import Registry, diagnose
from motioncraft.plugins.spec import ModalitySpec
from motioncraft.testing.models import TINY_BACKBONE as _MODELS_BACKBONE
from motioncraft.testing.models import TINY_TEXT

#: motion lengths (frames at 30 fps) the encoder is run at; 1 catches off-by-one alignment at the start
ENCODER_LENGTHS: tuple[int, ...] = (1, 7, 32, 61)
#: tiny stage-1 backbone the zero-init and training checks build (2 blocks of 12 x 16), its text width
#: that of :data:`~motioncraft.testing.models.TINY_TEXT`, the tiny text encoder on the offline MiniLM backend
TINY_BACKBONE: Mapping[str, Any] = {**_MODELS_BACKBONE, "text_dim": TINY_TEXT["width"]}
_CONTRACT = ("feature_dim", "out_dim", "feature_rate", "motion_fps")
_ATOL = 1e-5


# ------------------------------------------------------------------------------------------------ checks
def check_spec(spec: ModalitySpec) -> None:
    """The spec is valid and complete: what discovery and ``plugins doctor`` check, plus the call contracts."""
    if not isinstance(spec, ModalitySpec):
        raise AssertionError(f"expected a ModalitySpec, got {type(spec).__name__}")
    record = Registry.from_specs([spec]).records[0]
    _require(spec, record.ok, f"spec is {record.status}: {record.error}")
    problems = [f"{c.label}: {c.detail}" for c in diagnose(record) if not c.ok]
    _require(spec, not problems, "; ".join(problems))
    from torch import nn

    encoder_class = spec.load_encoder_class()
    _require(spec, issubclass(encoder_class, nn.Module), f"{spec.encoder_ref} is not a torch.nn.Module subclass")
    _require_call(spec, encoder_class, spec.encoder_ref, (), dict.fromkeys(_CONTRACT, 1))
    if spec.dataset_ref is not None:
        _require_call(
            spec,
            spec.load_dataset_adapter(),
            spec.dataset_ref,
            (None, "train", 1, 1),
            {"train": False, "normalizer": None, "normalize": False},
        )
    bad = [s for s in spec.input_suffixes if not (isinstance(s, str) and s.startswith(".") and s == s.lower())]
    _require(spec, not bad, f"input_suffixes must be lowercase and start with '.', got {bad}")
    folder = spec.recipe_dir()
    if folder is not None:
        _check_recipes(spec, Path(folder))


def check_features(
    spec: ModalitySpec,
    sample_input: Any,
    *,
    sample_rate: int | None = None,
    duration: float | None = None,
    rel_tol: float = 0.02,
) -> np.ndarray:
    """``spec.extract(sample_input, sample_rate)`` has shape ``(T, feature_dim)``, float32, finite values, and
    ``T`` within ``max(1, rel_tol * expected)`` of ``duration * feature_rate``; returns the features.

    ``duration`` (seconds) defaults to ``len(sample_input) / sample_rate`` for an array and to the file's
    duration for an audio file; give it for any other input.
    """
    seconds = _duration(sample_input, sample_rate) if duration is None else float(duration)
    features = spec.extract(sample_input, sample_rate=sample_rate)
    _require(
        spec, isinstance(features, np.ndarray), f"the extractor returned a {type(features).__name__}, not a numpy array"
    )
    _require(
        spec,
        features.ndim == 2 and features.shape[1] == spec.feature_dim and features.shape[0] >= 1,
        f"the extractor returned shape {features.shape}; the spec declares (T, {spec.feature_dim})",
    )
    _require(spec, features.dtype == np.float32, f"the extractor returned dtype {features.dtype}, expected float32")
    _require(spec, bool(np.isfinite(features).all()), "the extracted features contain NaN or infinite values")
    expected = seconds * spec.feature_rate
    _require(
        spec,
        abs(features.shape[0] - expected) <= max(1.0, rel_tol * expected),
        f"{seconds:g} s of input gave {features.shape[0]} feature frames; at the declared feature_rate "
        f"{spec.feature_rate:g} Hz that should be about {expected:g} (is feature_rate right?)",
    )
    again = spec.extract(sample_input, sample_rate=sample_rate)
    _require(spec, np.array_equal(features, again), "extracting the same input twice gave different features")
    return features


def check_encoder(
    spec: ModalitySpec,
    *,
    lengths: Sequence[int] = ENCODER_LENGTHS,
    out_dim: int = 16,
    encoder_options: Mapping[str, Any] | None = None,
) -> None:
    """The condition encoder keeps the core's contract (see the module docstring)."""
    import torch

    from motioncraft.models.control_branch import expected_condition_frames
    from motioncraft.motion.layout import FPS

    with _local_rng(1):
        args = {"feature_dim": spec.feature_dim, "out_dim": out_dim, "feature_rate": float(spec.feature_rate)}
        encoder = spec.load_encoder_class()(**args, motion_fps=float(FPS), **dict(encoder_options or {}))
        encoder.eval()
        name = spec.encoder_ref
        stats: Any = getattr(encoder, "set_feature_stats", None)  # _require checks that it is callable
        _require(spec, callable(stats), f"{name} has no set_feature_stats(mean, std); stage-2 training calls it")
        stats(torch.zeros(spec.feature_dim), torch.ones(spec.feature_dim))
        declared = getattr(encoder, "out_dim", out_dim)
        _require(spec, declared == out_dim, f"{name}(out_dim={out_dim}) reports out_dim={declared}")
        rate = getattr(encoder, "feature_rate", None)
        _require(
            spec,
            isinstance(rate, int | float) and math.isclose(rate, spec.feature_rate),
            f"{name} must keep its feature_rate as an attribute (ControlBranch reads it), got {rate!r}",
        )
        slack = max(1.0, FPS / spec.feature_rate)
        with torch.no_grad():
            for frames in lengths:
                length = max(1, expected_condition_frames(frames, spec.feature_rate))
                x = torch.randn(2, length, spec.feature_dim)
                out = encoder(x, None, num_frames=frames)
                _require_states(spec, out, (2, frames, out_dim), f"{length} feature frames with num_frames={frames}")
                longer = encoder(x, None, num_frames=frames + 3)  # the condition ends before the motion
                _require_states(
                    spec, longer, (2, frames + 3, out_dim), f"{length} feature frames with num_frames={frames + 3}"
                )
                free = encoder(x)
                ok = free.dim() == 3 and free.shape[0] == 2 and free.shape[2] == out_dim
                ok = ok and abs(free.shape[1] - length * FPS / spec.feature_rate) <= slack
                _require(
                    spec,
                    ok,
                    f"{name} gave {tuple(free.shape)} for {length} feature frames without num_frames; expected "
                    f"(2, ~{length * FPS / spec.feature_rate:.0f}, {out_dim}) motion-rate frames",
                )
                alone = encoder(x[1:], None, num_frames=frames)
                _require(
                    spec,
                    torch.allclose(alone, out[1:], atol=_ATOL, rtol=1e-4),
                    f"{name}: a batch row's output depends on the other rows (batch statistics in eval mode?)",
                )
            _check_mask(spec, encoder, max(lengths), out_dim)
        _check_gradients(spec, encoder, max(lengths))


def check_zero_init(spec: ModalitySpec, backbone: Any = None, *, num_frames: int = 24) -> None:
    """A new branch for this modality leaves ``backbone`` (default: a tiny random one) exactly unchanged.

    ``backbone`` may be a :class:`~motioncraft.models.backbone.MotionCraftBackbone` or a model holding one as
    ``.backbone``. Also checks that the condition changes the residuals once the zero layers are non-zero.
    """
    import torch

    from motioncraft.models.control_branch import ControlBranch, expected_condition_frames
    from motioncraft.motion.layout import FRAME_DIM

    with _local_rng(2):
        net = _tiny_backbone() if backbone is None else getattr(backbone, "backbone", backbone)
        was_training = net.training
        net.eval()
        before = _snapshot(net)
        branch = ControlBranch.for_modality(net, spec).eval()
        _require(spec, _unchanged(before, net), "building a branch changed the backbone's weights")
        b, frames = 2, min(num_frames, net.config.max_frames)
        x_t = torch.randn(b, frames, FRAME_DIM)
        t = torch.tensor([17, 901])
        text = torch.randn(b, 5, net.config.text_dim)
        text_mask = torch.tensor([[True] * 5, [True] * 3 + [False] * 2])
        frame_mask = torch.arange(frames)[None] < torch.tensor([[frames], [frames - 5]])
        length = expected_condition_frames(frames, spec.feature_rate)
        features = torch.randn(b, length, spec.feature_dim) * 3.0
        cond_mask = torch.ones(b, length, dtype=torch.bool)
        cond_mask[1, length // 2 :] = False
        with torch.no_grad():
            bare = net(x_t, t, text, text_mask, frame_mask)
            h, t_emb, context = net.prepare(x_t, t, text, text_mask)
            residuals = branch(h, t_emb, features, cond_mask, context=context, frame_mask=frame_mask)
            for i, r in enumerate(residuals):
                _require(
                    spec,
                    bool((r == 0).all()),
                    f"branch residual {i} is not exactly zero at initialisation (max |r| = {r.abs().max().item():.3g}); "
                    "the condition encoder must return finite values and the branch's output layers start at zero",
                )
            attached = net(x_t, t, text, text_mask, frame_mask, residuals)
            _require(
                spec,
                torch.equal(attached, bare),
                "the backbone's output changed when the new branch was attached "
                f"(max difference {(attached - bare).abs().max().item():.3g})",
            )
            for layer in (branch.cond_proj, *branch.zero_projs):
                layer.weight.normal_(0.0, 0.5)
            first = branch(h, t_emb, features, cond_mask, context=context, frame_mask=frame_mask)
            other = branch(
                h, t_emb, torch.randn_like(features) * 3.0, cond_mask, context=context, frame_mask=frame_mask
            )
            _require(
                spec,
                not torch.allclose(first[0], other[0]),
                f"the branch's residuals do not depend on the {spec.name} features: {spec.encoder_ref} ignores its input",
            )
        net.train(was_training)


def check_training(
    spec: ModalitySpec,
    steps: int = 3,
    *,
    workdir: str | Path | None = None,
    window: int = 32,
    batch_size: int = 4,
    encoder_options: Mapping[str, Any] | None = None,
) -> list[float]:
    """A few stage-2 optimisation steps on a tiny model and dataset (written under ``workdir``, default a
    temporary folder); returns the losses.

    Stage 2 as :class:`~motioncraft.training.ControlTraining` runs it (x0 loss on noised windows, only the
    branch in the optimiser, the base frozen in eval mode, the encoder given the dataset's feature statistics),
    without Lightning and without looking the modality up among the installed plugins.
    """
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    if workdir is not None:
        return _train(spec, steps, Path(workdir), window, batch_size, encoder_options)
    with tempfile.TemporaryDirectory(prefix=f"motioncraft-conformance-{spec.name}-") as tmp:
        return _train(spec, steps, Path(tmp), window, batch_size, encoder_options)


def check_scoring(spec: ModalitySpec, *, workdir: str | Path | None = None, window: int | None = None) -> None:
    """The spec's evaluation parts: its task (:func:`~motioncraft.evaluation.tasks.modality_task`), its beat
    reader on random features, and each plugin metric on a batch of a tiny dataset (under ``workdir``, default
    a temporary folder) cut with the spec's window (or ``window``)."""
    from motioncraft.errors import ConfigError
    from motioncraft.evaluation.tasks import modality_task

    try:
        task = modality_task(spec)
    except ConfigError as exc:
        raise AssertionError(f"modality {spec.name!r}: {exc}") from None
    if task.beats is not None:
        _check_beats(spec, task.beats)
    if not task.plugin_metrics:
        return
    if workdir is not None:
        _check_plugin_metrics(spec, task.plugin_metrics, Path(workdir), window or spec.window)
        return
    with tempfile.TemporaryDirectory(prefix=f"motioncraft-conformance-{spec.name}-") as tmp:
        _check_plugin_metrics(spec, task.plugin_metrics, Path(tmp), window or spec.window)


def run_conformance(
    spec_or_name: ModalitySpec | str,
    sample_input: Any = None,
    *,
    sample_rate: int | None = None,
    duration: float | None = None,
    steps: int = 3,
    training: bool = True,
) -> list[str]:
    """Run every check on a spec or an installed modality's name; returns the names of the checks that ran.

    ``check_features`` runs only with a ``sample_input``; ``check_training`` only with ``training``. All
    failures are reported together in one :class:`AssertionError`.
    """
    spec = resolve_spec(spec_or_name)
    checks: list[tuple[str, Callable[[], Any]]] = [("check_spec", lambda: check_spec(spec))]
    if sample_input is not None:
        checks.append(
            ("check_features", lambda: check_features(spec, sample_input, sample_rate=sample_rate, duration=duration))
        )
    checks += [
        ("check_encoder", lambda: check_encoder(spec)),
        ("check_zero_init", lambda: check_zero_init(spec)),
        ("check_scoring", lambda: check_scoring(spec)),
    ]
    if training:
        checks.append(("check_training", lambda: check_training(spec, steps)))
    failures = []
    for label, check in checks:
        try:
            check()
        except AssertionError as exc:
            failures.append(f"{label}: {exc}")
        except Exception as exc:  # a plugin may fail in any way; report it beside the others
            failures.append(f"{label}: raised {type(exc).__name__}: {exc}")
    if failures:
        raise AssertionError(f"{len(failures)} conformance check(s) failed: " + " | ".join(failures))
    return [label for label, _ in checks]


def resolve_spec(spec_or_name: ModalitySpec | str) -> ModalitySpec:
    """The spec itself, or the installed spec of that modality name (a PluginError when absent)."""
    if isinstance(spec_or_name, str):
        return Registry.discover().get(spec_or_name)
    return spec_or_name


# ------------------------------------------------------------------------------------------------ pytest form
class ConformanceSuite:
    """Subclass as ``class TestMyConformance(ConformanceSuite)`` with ``spec = SPEC`` (or a modality name) and
    ``sample_input`` (plus ``sample_rate`` or ``duration`` when they cannot be inferred); pytest runs one test
    per check. Without a ``sample_input`` the feature test is skipped.
    """

    spec: ModalitySpec | str
    sample_input: Any = None
    sample_rate: int | None = None
    duration: float | None = None
    training_steps: int = 3
    encoder_options: Mapping[str, Any] | None = None

    def _spec(self) -> ModalitySpec:
        return resolve_spec(self.spec)

    def test_spec(self) -> None:
        check_spec(self._spec())

    def test_features(self) -> None:
        if self.sample_input is None:
            import pytest

            pytest.skip("no sample_input given for the feature extractor")
        check_features(self._spec(), self.sample_input, sample_rate=self.sample_rate, duration=self.duration)

    def test_encoder(self) -> None:
        check_encoder(self._spec(), encoder_options=self.encoder_options)

    def test_zero_init(self) -> None:
        check_zero_init(self._spec())

    def test_training(self, tmp_path: Path) -> None:
        check_training(self._spec(), self.training_steps, workdir=tmp_path, encoder_options=self.encoder_options)

    def test_scoring(self, tmp_path: Path) -> None:
        check_scoring(self._spec(), workdir=tmp_path)


# ------------------------------------------------------------------------------------------------ internals
def _require(spec: ModalitySpec, ok: bool, message: str) -> None:
    if not ok:
        raise AssertionError(f"modality {getattr(spec, 'name', '?')!r}: {message}")


def _require_call(spec: ModalitySpec, target: Any, ref: str, args: tuple[Any, ...], kwargs: dict[str, Any]) -> None:
    try:
        inspect.signature(target).bind(*args, **kwargs)
    except TypeError as exc:
        shown = ", ".join([*map(repr, args), *(f"{k}=..." for k in kwargs)])
        raise AssertionError(f"modality {spec.name!r}: {ref} cannot be called as ({shown}): {exc}") from None
    except ValueError:  # no signature (builtins): nothing to check
        pass


def _check_beats(spec: ModalitySpec, reader: Callable[[Any, float], Any]) -> None:
    frames = max(3, round(4 * spec.feature_rate))
    with _local_rng(5):
        features = np.abs(np.random.standard_normal((frames, spec.feature_dim))).astype(np.float32)
    times = [np.asarray(reader(features, float(spec.feature_rate)), dtype=np.float64) for _ in range(2)]
    span = frames / spec.feature_rate
    _require(
        spec,
        times[0].ndim == 1
        and bool(np.isfinite(times[0]).all())
        and bool(np.all(np.diff(times[0]) >= 0))
        and bool(np.all((times[0] >= 0) & (times[0] <= span))),
        f"{spec.beats_ref} must return sorted, finite beat times in seconds within [0, {span:g}], got {times[0][:8]!r}",
    )
    _require(spec, np.array_equal(times[0], times[1]), f"{spec.beats_ref} gives other beats on a second call")


def _check_plugin_metrics(spec: ModalitySpec, metrics: Mapping[str, Any], workdir: Path, window: int) -> None:
    import torch

    from motioncraft.data.store import MotionStore
    from motioncraft.data.windows import collate

    store = MotionStore.open(_tiny_dataset(spec, workdir / "data", window))
    windows = _windows(spec, store, window, normalize=False)
    batch = {**collate([windows[i] for i in range(min(4, len(windows)))]), "rate": {spec.name: spec.feature_rate}}
    for key, cls in metrics.items():
        metric = cls()
        metric.update(batch["motion"], batch)
        out = metric.compute()
        value = out.get(key) if isinstance(out, Mapping) else out
        ok = value is not None and bool(torch.isfinite(torch.as_tensor(value, dtype=torch.float64)).all())
        _require(
            spec,
            ok and torch.as_tensor(value).numel() == 1,
            f"metric {key!r} ({cls.__qualname__}) must compute one finite figure, got {out!r}",
        )


def _check_recipes(spec: ModalitySpec, folder: Path) -> None:
    import yaml

    for path in sorted(folder.rglob("*.yaml")):
        try:
            data = yaml.safe_load(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
            raise AssertionError(f"modality {spec.name!r}: recipe {path} cannot be read ({exc})") from None
        _require(spec, isinstance(data, dict), f"recipe {path} is not a YAML mapping")
        declared = data.get("modalities", [])
        declared = [declared] if isinstance(declared, str) else declared
        _require(
            spec,
            isinstance(declared, list) and all(isinstance(m, str) for m in declared),
            f"recipe {path}: 'modalities' must be a list of names, got {declared!r}",
        )


def _duration(sample_input: Any, sample_rate: int | None) -> float:
    if isinstance(sample_input, str | Path):
        import soundfile as sf

        try:
            return float(sf.info(str(sample_input)).duration)
        except Exception:  # soundfile raises several types; this is only a guess at the duration
            raise ValueError(f"cannot tell the duration of {sample_input}; pass duration= (seconds)") from None
    if sample_rate is None or not sample_rate > 0:
        raise ValueError("pass sample_rate= (or duration= in seconds) with an array sample_input")
    return len(sample_input) / float(sample_rate)


def _require_states(spec: ModalitySpec, out: Any, shape: tuple[int, ...], what: str) -> None:
    import torch

    _require(spec, isinstance(out, torch.Tensor), f"{spec.encoder_ref} returned a {type(out).__name__}, not a tensor")
    _require(
        spec, tuple(out.shape) == shape, f"{spec.encoder_ref} returned {tuple(out.shape)} for {what}, expected {shape}"
    )
    _require(spec, out.dtype == torch.float32, f"{spec.encoder_ref} returned dtype {out.dtype} for float32 input")
    _require(spec, bool(torch.isfinite(out).all()), f"{spec.encoder_ref} returned NaN or infinite values for {what}")


def _check_mask(spec: ModalitySpec, encoder: Any, frames: int, out_dim: int) -> None:
    import torch

    from motioncraft.models.control_branch import expected_condition_frames

    length = max(2, expected_condition_frames(frames, spec.feature_rate))
    x = torch.randn(2, length, spec.feature_dim)
    mask = torch.ones(2, length, dtype=torch.bool)
    mask[1, length // 2 :] = False
    name = spec.encoder_ref
    out = encoder(x, mask, num_frames=frames)
    _require_states(spec, out, (2, frames, out_dim), f"a masked batch of {length} feature frames")
    _require(
        spec,
        torch.allclose(
            encoder(x, torch.ones_like(mask), num_frames=frames), encoder(x, None, num_frames=frames), atol=_ATOL
        ),
        f"{name}: an all-True mask gives another output than no mask",
    )
    garbage = x.clone()
    garbage[~mask] = torch.randn(int((~mask).sum()), spec.feature_dim) * 1e3
    _require(
        spec,
        torch.allclose(encoder(garbage, mask, num_frames=frames), out, atol=_ATOL, rtol=1e-4),
        f"{name}: feature frames where the mask is False change the output (padding leaks into the condition)",
    )


def _check_gradients(spec: ModalitySpec, encoder: Any, frames: int) -> None:
    import torch

    from motioncraft.models.control_branch import expected_condition_frames

    encoder.train()
    length = max(1, expected_condition_frames(frames, spec.feature_rate))
    x = torch.randn(2, length, spec.feature_dim, requires_grad=True)
    out = encoder(x, None, num_frames=frames)
    (out * torch.randn_like(out)).sum().backward()
    params = [(n, p) for n, p in encoder.named_parameters() if p.requires_grad]
    _require(spec, bool(params), f"{spec.encoder_ref} has no trainable parameters")
    unused = [n for n, p in params if p.grad is None]
    _require(spec, not unused, f"{spec.encoder_ref}: parameters {unused[:5]} get no gradient (unused parameters)")
    _require(
        spec,
        all(bool(torch.isfinite(p.grad).all()) for _, p in params),
        f"{spec.encoder_ref}: non-finite parameter gradients",
    )
    _require(spec, any(bool(p.grad.any()) for _, p in params), f"{spec.encoder_ref}: all parameter gradients are zero")
    _require(
        spec,
        x.grad is not None and bool(x.grad.any()),
        f"{spec.encoder_ref}: the output does not depend on the features (zero input gradient)",
    )
    encoder.zero_grad(set_to_none=True)
    encoder.eval()


@contextmanager
def _local_rng(seed: int) -> Iterator[None]:
    """Seeded torch randomness that leaves the caller's global generator state as it was."""
    import torch

    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        yield


def _tiny_backbone() -> Any:
    import torch

    from motioncraft.models.backbone import MotionCraftBackbone
    from motioncraft.models.config import BackboneConfig

    net = MotionCraftBackbone(BackboneConfig(**TINY_BACKBONE))
    with torch.no_grad():  # non-trivial weights everywhere, so an exact match is not a coincidence of zeros
        for p in net.parameters():
            p.add_(torch.randn_like(p) * 0.1)
    return net


def _snapshot(module: Any) -> dict[str, Any]:
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


def _unchanged(before: Mapping[str, Any], module: Any) -> bool:
    import torch

    after = module.state_dict()
    return before.keys() == after.keys() and all(torch.equal(before[k], after[k]) for k in before)


def _tiny_dataset(spec: ModalitySpec, out: Path, window: int) -> Path:
    """5 train and 1 val sequences of ``window``-``2 window`` frames with random motion and features."""
    from motioncraft.data.store import DatasetWriter
    from motioncraft.data.windows import feature_frames
    from motioncraft.motion.layout import FRAME_DIM, SLICES

    rng = np.random.default_rng(0)
    present = np.ones(FRAME_DIM, dtype=bool)
    present[SLICES["face_shape"]] = False
    with DatasetWriter(
        out, name=f"conformance-{spec.name}", licence="CC0-1.0", modalities={spec.name: float(spec.feature_rate)}
    ) as writer:
        for i in range(6):
            frames = int(rng.integers(window, 2 * window))
            motion = (0.3 * rng.standard_normal((frames, FRAME_DIM))).astype(np.float32)
            length = max(1, feature_frames(frames, spec.feature_rate))
            features = rng.standard_normal((length, spec.feature_dim)).astype(np.float32)
            writer.add(
                f"seq{i}",
                motion,
                present,
                "train" if i < 5 else "val",
                [f"a person moves with the {spec.name} signal, take {i}"],
                features={spec.name: features},
            )
    return out


def _windows(spec: ModalitySpec, store: Any, window: int, *, normalize: bool = True) -> Any:
    from motioncraft.data.windows import feature_frames, modality_windows
    from motioncraft.errors import ConfigError
    from motioncraft.motion.layout import FRAME_DIM

    adapter = None if spec.dataset_ref is None else spec.load_dataset_adapter()
    try:
        windows = modality_windows(store, "train", spec.name, window, window, adapter=adapter, normalize=normalize)
    except ConfigError as exc:
        raise AssertionError(f"modality {spec.name!r}: {exc}") from None
    _require(spec, len(windows) > 0, f"{spec.dataset_ref} found no training windows of {window} frames")
    item = windows[0]
    cond = item.get("cond", {}).get(spec.name)
    expected = (feature_frames(window, spec.feature_rate), spec.feature_dim)
    _require(
        spec,
        tuple(item["motion"].shape) == (window, FRAME_DIM) and cond is not None and tuple(cond.shape) == expected,
        f"{spec.dataset_ref or 'FixedWindows'} items must hold motion ({window}, {FRAME_DIM}) and "
        f"cond[{spec.name!r}] {expected}; got motion {tuple(item['motion'].shape)}, "
        f"cond {None if cond is None else tuple(cond.shape)}",
    )
    return windows


def _train(
    spec: ModalitySpec,
    steps: int,
    workdir: Path,
    window: int,
    batch_size: int,
    encoder_options: Mapping[str, Any] | None,
) -> list[float]:
    import torch
    from torch.utils.data import DataLoader

    from motioncraft.data.store import MotionStore
    from motioncraft.data.windows import collate
    from motioncraft.diffusion import GaussianDiffusion, x0_loss
    from motioncraft.models.config import BackboneConfig
    from motioncraft.models.control_branch import ControlBranch
    from motioncraft.models.controlled import ControlledModel
    from motioncraft.models.text_to_motion import TextToMotionModel

    store = MotionStore.open(_tiny_dataset(spec, workdir / "data", window))
    windows = _windows(spec, store, window)
    with _local_rng(3):
        base = TextToMotionModel(BackboneConfig(**TINY_BACKBONE), dict(TINY_TEXT))
        base.requires_grad_(False).eval()
        frozen = _snapshot(base)
        branch = ControlBranch.for_modality(base.backbone, spec, encoder_options=encoder_options).train()
        # what ControlTraining installs (motioncraft.training.feature_statistics, which would import Lightning)
        train = np.concatenate([store.features(s, spec.name) for s in store.split("train")])
        std = np.maximum(train.std(axis=0), 1e-6)
        branch.encoder.set_feature_stats(torch.as_tensor(train.mean(axis=0)), torch.as_tensor(std))
        model = ControlledModel(base, {spec.name: branch})
        encoder_init = _snapshot(branch.encoder)
        branch_init = _snapshot(branch)
        diffusion = GaussianDiffusion()
        optimizer = torch.optim.Adam([p for p in branch.parameters() if p.requires_grad], lr=1e-3)
        loader = DataLoader(windows, batch_size=batch_size, shuffle=True, collate_fn=collate)
        losses: list[float] = []
        while len(losses) < steps:
            for batch in loader:
                x0 = batch["motion"]
                t = torch.randint(0, diffusion.num_steps, (x0.shape[0],))
                x_t = diffusion.q_sample(x0, t)
                text = base.encode_text(list(batch["caption"]))
                conds = {spec.name: (batch["cond"][spec.name], batch["cond_mask"][spec.name])}
                pred = model(x_t, diffusion.model_timesteps(t), text, batch["frame_mask"], conds)
                loss = x0_loss(pred, x0, batch["present"], batch["frame_mask"])
                _require(
                    spec, bool(torch.isfinite(loss)), f"non-finite stage-2 loss {loss.item()} at step {len(losses)}"
                )
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                grads = [p.grad for p in branch.parameters() if p.grad is not None]
                _require(spec, all(bool(torch.isfinite(g).all()) for g in grads), "non-finite gradients in the branch")
                optimizer.step()
                losses.append(float(loss.detach()))
                if len(losses) == steps:
                    break
    _require(spec, _unchanged(frozen, base), "stage-2 training changed the frozen base model")
    _require(spec, not _unchanged(branch_init, branch), "the branch did not change in training")
    if steps >= 3:  # zero layers first, then the blocks and the input projection, then the encoder
        _require(
            spec,
            not _unchanged(encoder_init, branch.encoder),
            f"{spec.encoder_ref} did not train in {steps} steps (no gradient reaches it through the branch)",
        )
    _require(spec, all(math.isfinite(v) for v in losses), f"non-finite losses {losses}")
    return losses
