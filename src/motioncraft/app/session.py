"""One generation request of the web app, independent of the web framework: inputs in, files out.

:class:`Studio` holds the loaded pipeline and the app's own temporary folder; :meth:`Studio.generate` turns
a :class:`Request` into a :class:`Result` (the motion, its MP4 with sound, npz / BVH / GLB / ``motion.json``
downloads and the 3D view's HTML), all written under that folder. Uploaded files are first copied into it
under sanitised names (:meth:`Studio.store_upload`), so nothing a browser sends is ever used as a path.
"""

from __future__ import annotations

import hashlib
import json
import platform
import re
import shutil
import tempfile
import uuid
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from motioncraft import __version__
from motioncraft.errors import ConfigError, InputFileError

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.app.live import LiveSession

__all__ = ["AUDIO_SUFFIXES", "Request", "Result", "Studio"]

AUDIO_SUFFIXES = (".wav", ".flac", ".ogg", ".mp3")
_SAFE = re.compile(r"[^A-Za-z0-9._-]+")


@dataclass(frozen=True)
class Request:
    """What the page sends. ``timeline``: lines ``SECONDS caption`` (overrides ``text``); ``inputs``: modality
    name -> uploaded file; ``guidance`` / ``scales``: condition name -> weight (missing: the model's default)."""

    text: str | None = None
    timeline: str | None = None
    inputs: Mapping[str, str | Path] = field(default_factory=dict)
    seconds: float | None = None
    seed: int = 0
    steps: int = 50
    guidance: Mapping[str, float] = field(default_factory=dict)
    scales: Mapping[str, float] = field(default_factory=dict)
    style: str = "skeleton"


@dataclass(frozen=True)
class Result:
    """A finished request: its folder, the motion and the files written for it."""

    folder: Path
    motion: Any
    video: Path
    downloads: dict[str, Path]
    viewer: str


class Studio:
    """A loaded :class:`~motioncraft.MotionCraft` pipeline serving requests, with its own temporary folder.

    ``root``: where uploads and results go (default: a new ``motioncraft-serve-*`` temporary folder, removed
    by :meth:`close`). ``max_seconds`` bounds the motion length a request may ask for; ``video_size`` is the
    MP4's ``(width, height)``.
    """

    def __init__(
        self,
        pipeline: Any,
        *,
        root: str | Path | None = None,
        max_seconds: float = 30.0,
        video_size: tuple[int, int] = (640, 360),
        max_steps: int = 200,
    ):
        self.pipeline = pipeline
        self._owns_root = root is None
        self.root = Path(tempfile.mkdtemp(prefix="motioncraft-serve-") if root is None else root).resolve()
        self.root.mkdir(parents=True, exist_ok=True)
        self.uploads = self.root / "uploads"
        self.results = self.root / "results"
        self.uploads.mkdir(exist_ok=True)
        self.results.mkdir(exist_ok=True)
        self.max_seconds = float(max_seconds)
        self.video_size = video_size
        self.max_steps = int(max_steps)

    # -- what the page offers -----------------------------------------------------------------
    @property
    def modalities(self) -> list[str]:
        """The conditions a request may carry besides text: one per loaded branch."""
        return list(self.pipeline.branches)

    @property
    def unloaded_modalities(self) -> list[str]:
        """Installed, working modality plugins the page cannot use because no branch of theirs is loaded."""
        from motioncraft.plugins.registry import Registry

        registry = getattr(self.pipeline, "registry", None) or Registry.discover()
        return sorted(set(registry.specs()) - set(self.modalities))

    def is_audio(self, modality: str) -> bool:
        """Whether ``modality`` takes audio (upload or microphone) rather than another file."""
        from motioncraft.errors import PluginError
        from motioncraft.plugins.registry import Registry

        try:
            registry = getattr(self.pipeline, "registry", None) or Registry.discover()
            suffixes = registry.get(modality).input_suffixes
        except PluginError:  # a broken plugin: offer a plain file input
            return False
        return not suffixes or any(s.lower() in AUDIO_SUFFIXES for s in suffixes)

    @property
    def live_modality(self) -> str | None:
        """The loaded branch a microphone can drive live (the one whose plugin can stream), or None."""
        from motioncraft.generation.streaming import streamable_branches

        names = streamable_branches(self.pipeline)
        return names[0] if len(names) == 1 else None

    def open_live(
        self, sample_rate: int, *, text: str | None = None, seed: int = 0, steps: int | None = None
    ) -> LiveSession:
        """A :class:`~motioncraft.app.live.LiveSession` on the loaded model for a microphone at ``sample_rate``
        (``steps`` None: a stream's default, :func:`~motioncraft.generation.streaming.stream_steps`)."""
        from motioncraft.app.live import LiveSession
        from motioncraft.generation.streaming import stream_steps

        modality = self.live_modality
        if modality is None:
            raise ConfigError(
                "live motion needs exactly one loaded branch whose plugin can stream (its spec names a streamer)"
            )
        if steps is not None and not 1 <= int(steps) <= self.max_steps:
            raise ConfigError(f"steps must be between 1 and {self.max_steps} on this server, got {steps}")
        return LiveSession(
            self.pipeline,
            sample_rate=sample_rate,
            text=text,
            seed=seed,
            steps=stream_steps(self.pipeline, steps=steps),
            modality=modality,
            view_seconds=min(10.0, self.max_seconds),
        )

    # -- uploads --------------------------------------------------------------------------------
    def store_upload(self, source: str | Path, name: str | None = None) -> Path:
        """Copy an uploaded file into the app's upload folder under a fresh, sanitised name; returns the copy.

        ``name`` (the browser's file name) contributes only its last component's safe characters and suffix.
        """
        source = Path(source)
        if not source.is_file():
            raise InputFileError("upload not found", path=source.name)
        raw = (name or source.name).replace("\\", "/").rsplit("/", 1)[-1]
        stem = _SAFE.sub("_", Path(raw).stem).strip("._") or "upload"
        suffix = _SAFE.sub("", Path(raw).suffix.lower())[:10]
        target = (self.uploads / uuid.uuid4().hex / f"{stem[:60]}{suffix}").resolve()
        if not target.is_relative_to(self.uploads):  # cannot happen with the sanitised name; kept as a guard
            raise InputFileError("upload name is not allowed", path=raw)
        target.parent.mkdir()
        shutil.copyfile(source, target)
        return target

    # -- generation -----------------------------------------------------------------------------
    def generate(self, request: Request, progress: Callable[[int, int], None] | None = None) -> Result:
        """Run ``request``; every user error is a :class:`~motioncraft.errors.MotionCraftError` (one line)."""
        from motioncraft.export import export_motion
        from motioncraft.generation.timeline import read_timeline
        from motioncraft.motion.display import motion_viewer_html
        from motioncraft.render import render_motion

        self._check(request)
        folder = self.results / uuid.uuid4().hex
        folder.mkdir()
        texts: list[str] | str | None = request.text.strip() if request.text and request.text.strip() else None
        at = None
        if request.timeline and request.timeline.strip():
            plan = folder / "timeline.txt"
            plan.write_text(request.timeline, encoding="utf-8")
            texts, at = read_timeline(plan)
        inputs = {name: self._own(path) for name, path in request.inputs.items() if path}
        unknown = sorted(set(inputs) - set(self.modalities))
        if unknown:
            raise ConfigError(f"no branch is loaded for {', '.join(unknown)}")
        if texts is None and not inputs:
            raise ConfigError("give a prompt, a timeline or an input to generate from")
        seconds = request.seconds if request.seconds else None
        if seconds is not None and seconds > self.max_seconds:
            raise ConfigError(f"this server generates at most {self.max_seconds:g} s of motion, {seconds:g} s asked")
        for path in inputs.values():
            if path.suffix.lower() in AUDIO_SUFFIXES:
                _check_audio_length(path, self.max_seconds)
        motion = self.pipeline.generate(
            texts,
            conditions=inputs,
            seconds=seconds,
            at=at,
            seed=int(request.seed),
            steps=int(request.steps),
            guidance=dict(request.guidance) or None,
            scales=dict(request.scales) or None,
            progress=progress,
        )
        audio = next((p for p in inputs.values() if p.suffix.lower() in AUDIO_SUFFIXES), None)
        video = render_motion(
            motion,
            folder / "motion.mp4",
            audio=audio,
            size=self.video_size,
            style="mannequin" if request.style == "mannequin" else "skeleton",
        )
        downloads = {
            "npz": export_motion(motion, folder / "motion.npz", "amass"),
            "bvh": export_motion(motion, folder / "motion.bvh", "bvh"),
            "glb": export_motion(motion, folder / "motion.glb", "glb", mannequin=True),
        }
        downloads["json"] = _record(folder / "motion.json", motion, request, inputs, downloads)
        return Result(folder, motion, video, downloads, motion_viewer_html(motion, include_script=False))

    def close(self) -> None:
        """Remove the app's temporary folder (only when the studio created it)."""
        if self._owns_root:
            shutil.rmtree(self.root, ignore_errors=True)

    # -- internals ------------------------------------------------------------------------------
    def _check(self, request: Request) -> None:
        if not 1 <= int(request.steps) <= self.max_steps:
            raise ConfigError(f"steps must be between 1 and {self.max_steps} on this server, got {request.steps}")
        if request.seconds is not None and request.seconds != 0 and not request.seconds > 0:
            raise ConfigError(f"seconds must be positive, got {request.seconds}")

    def _own(self, path: str | Path) -> Path:
        """``path`` if it already lies in the upload folder, else a sanitised copy of it there."""
        resolved = Path(path).resolve()
        return resolved if resolved.is_relative_to(self.uploads) else self.store_upload(resolved)


def _check_audio_length(path: Path, max_seconds: float, rate: int = 8000) -> None:
    """Decode ``path`` block by block (memory independent of its length) and refuse it past ``max_seconds``."""
    from motioncraft.audio import iter_audio

    blocks = iter_audio(path, target_sr=rate, max_seconds=None)
    total = 0
    try:
        for block in blocks:
            total += len(block)
            if total / rate > max_seconds + 1e-6:
                raise InputFileError(f"lasts over {max_seconds:g} s, the longest this server takes", path=path.name)
    finally:
        blocks.close()


def _record(path: Path, motion: Any, request: Request, inputs: Mapping[str, Path], files: Mapping[str, Path]) -> Path:
    import torch

    from motioncraft.io.atomic import atomic_write_text

    provenance = json.loads(str(motion.meta.get("generation", "{}")))
    record = {
        "motioncraft": __version__,
        "source": "motioncraft serve",
        "frames": motion.num_frames,
        "fps": motion.fps,
        "seconds": motion.seconds,
        "seed": int(request.seed),
        "steps": int(request.steps),
        "guidance": dict(request.guidance),
        "scales": dict(request.scales),
        "timeline": provenance.get("timeline", []),
        "inputs": {name: {"file": p.name, "sha256": _sha256(p)} for name, p in inputs.items()},
        "checkpoints": {
            "model": provenance.get("model"),
            "backbone_id": provenance.get("backbone_id"),
            "branches": provenance.get("branches", {}),
        },
        "files": {k: p.name for k, p in files.items()},
        "versions": {"python": platform.python_version(), "torch": torch.__version__},
    }
    atomic_write_text(path, json.dumps(record, indent=2, sort_keys=True) + "\n")
    return path


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()
