"""Shared test configuration: offline hubs, one thread, and the team's real sample data."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO_ROOT.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """``../shared/data`` next to the checkout; tests using it skip when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real sample data not found at {SHARED_DATA} (team-only; see docs/design.md §10)")
    return SHARED_DATA


@pytest.fixture(autouse=True, scope="session")
def _torch_threads():
    try:
        import torch
    except ImportError:  # pragma: no cover
        yield
        return
    torch.set_num_threads(min(2, os.cpu_count() or 1))
    yield


# -- tiny trained-model stand-ins shared by the generation and CLI tests --------------------------
TINY_TEXT = {"backend": {"name": "minilm"}, "width": 32, "num_layers": 1, "num_heads": 2, "dropout": 0.0, "ff_dim": 64}


def _randomize(module, seed: int):
    """Non-zero weights everywhere (zero-init projections included) so every input matters."""
    import torch

    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in module.parameters():
            p.copy_(torch.randn(p.shape, generator=g) * 0.1)
    return module


@pytest.fixture(scope="session")
def model_dir(tmp_path_factory) -> Path:
    """A tiny untrained model bundle (2 blocks of 12x16) with the paper's diffusion schedule."""
    import torch

    from motioncraft.checkpoints import save_model
    from motioncraft.models.config import BackboneConfig
    from motioncraft.models.text_to_motion import TextToMotionModel

    torch.manual_seed(0)
    config = BackboneConfig.named(
        "tiny", num_layers=2, part_dim=16, ff_dim=32, num_heads=2, moe_placement="none", max_frames=64
    )
    model = TextToMotionModel(config, dict(TINY_TEXT))
    folder = tmp_path_factory.mktemp("bundle") / "model"
    save_model(model, folder, extra={"diffusion": {"num_steps": 1000, "beta_start": 1e-4, "beta_end": 0.02}})
    return folder


@pytest.fixture(scope="session")
def branch_dirs(model_dir, tmp_path_factory) -> dict[str, Path]:
    """Speech and music branches for ``model_dir`` with random (non-zero) weights."""
    from motioncraft.checkpoints import load_model, state_fingerprint
    from motioncraft.checkpoints.branch import save_branch
    from motioncraft.models.control_branch import ControlBranch
    from motioncraft.plugins.registry import Registry

    base = load_model(model_dir)
    registry = Registry.discover()
    out = {}
    for i, name in enumerate(("speech", "music")):
        record = next(r for r in registry.records if r.name == name)
        branch = _randomize(ControlBranch.for_modality(base.backbone, record.spec, cond_dim=16), seed=10 + i)
        folder = tmp_path_factory.mktemp(f"branch-{name}") / "branch"
        save_branch(
            branch,
            folder,
            modality=name,
            plugin_distribution=record.distribution,
            plugin_version=record.version,
            backbone_id=state_fingerprint(base.backbone),
            config={"run": {"window": 48}},
        )
        out[name] = folder
    return out


# -- hypothesis: deterministic examples in CI, so a green run on a commit stays green --------------
try:
    from hypothesis import settings as _hypothesis_settings

    _hypothesis_settings.register_profile("ci", derandomize=True, deadline=None)
    if os.environ.get("CI"):
        _hypothesis_settings.load_profile("ci")
except ImportError:  # pragma: no cover - hypothesis is a dev dependency
    pass


# -- float64 off the CPU: MPS has no float64, and elsewhere it is slow ---------------------------------
@pytest.fixture
def float64_off_cpu():
    """A context manager recording every op that makes a float64 tensor on a non-CPU device.

    Run the code on ``meta`` tensors inside it and assert the list it yields stays empty.
    """
    import contextlib

    import torch
    from torch.utils._python_dispatch import TorchDispatchMode
    from torch.utils._pytree import tree_leaves

    class Watch(TorchDispatchMode):
        def __init__(self, seen):
            super().__init__()
            self.seen = seen

        def __torch_dispatch__(self, func, types, args=(), kwargs=None):
            out = func(*args, **(kwargs or {}))
            for leaf in tree_leaves(out):
                if isinstance(leaf, torch.Tensor) and leaf.dtype == torch.float64 and leaf.device.type != "cpu":
                    self.seen.append(f"{func} on {leaf.device}")
            return out

    @contextlib.contextmanager
    def watch():
        seen: list[str] = []
        with Watch(seen):
            yield seen

    return watch


# -- phone, browser and video audio, encoded in the test by the ffmpeg binary imageio-ffmpeg bundles ------------
#: container suffix -> audio codec: AAC in M4A (phones), Opus in WebM (browsers), AAC in H.264 MP4/MOV videos
MEDIA_AUDIO_CODECS = {"m4a": "aac", "webm": "libopus", "mp4": "aac", "mov": "aac"}
_VIDEO = ("-c:v", "libx264", "-pix_fmt", "yuv420p")


def _encode_media(source: Path, out: Path, *, audio: bool = True, video_seconds: float = 2.0) -> Path:
    import subprocess

    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg", reason="needs the ffmpeg binary imageio-ffmpeg bundles")
    suffix = out.suffix.lstrip(".")
    video = suffix in ("mp4", "mov")
    inputs, outputs = [], []  # ffmpeg wants every input before the output options
    if audio:
        inputs += ["-i", str(source)]
        outputs += ["-map", "0:a", "-c:a", MEDIA_AUDIO_CODECS[suffix]]
    if video:
        picture = "color=c=gray:s=64x48:r=25" + ("" if audio else f":d={video_seconds}")
        inputs += ["-f", "lavfi", "-i", picture]
        outputs += ["-map", f"{int(audio)}:v", *_VIDEO] + (["-shortest"] if audio else [])
    cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-loglevel", "error", "-y", *inputs, *outputs]
    subprocess.run([*cmd, str(out)], check=True, capture_output=True)
    return out


@pytest.fixture(scope="session")
def encode_media():
    """``encode_media(source, out, audio=True)``: encode an audio file as ``out`` by its suffix (m4a, webm, mp4,
    mov; :data:`MEDIA_AUDIO_CODECS`); mp4/mov get a grey picture, ``audio=False`` a video without sound.
    Skips the test when imageio-ffmpeg (the ``render`` extra) is not installed."""
    return _encode_media
