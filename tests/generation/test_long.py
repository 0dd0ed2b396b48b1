"""Long motions: exact length from long audio, bounded memory, and seams as smooth as window interiors."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch

from motioncraft.checkpoints import save_model
from motioncraft.generation import MotionCraft
from motioncraft.generation.windows import plan_windows
from motioncraft.motion.layout import FRAME_DIM, SLICES
from motioncraft.skeleton.fk import joint_positions


@pytest.fixture(scope="module")
def smooth_model(tmp_path_factory):
    """A tiny model trained for a few hundred steps on smooth motions, so its samples are smooth too."""
    from motioncraft.training import TextToMotionTraining

    torch.manual_seed(0)
    module = TextToMotionTraining(
        size="tiny",
        backbone={
            "num_layers": 2,
            "part_dim": 16,
            "ff_dim": 32,
            "num_heads": 2,
            "moe_placement": "none",
            "max_frames": 64,
        },
        text_width=32,
        text_layers=1,
        text_heads=2,
        text_ff_dim=64,
        cond_dropout=0.2,
        lr=3e-3,
    )
    g = torch.Generator().manual_seed(0)
    t = torch.arange(64) / 30.0
    motion = torch.zeros(8, 64, FRAME_DIM)
    for i in range(8):
        freq = 0.5 + 0.25 * i
        phase = torch.rand(FRAME_DIM, generator=g) * 6.28
        motion[i] = 0.8 * torch.sin(2 * torch.pi * freq * t[:, None] + phase)
    batch = {
        "motion": motion,
        "frame_mask": torch.ones(8, 64, dtype=torch.bool),
        "present": torch.ones(8, FRAME_DIM, dtype=torch.bool),
        "caption": [f"a person sways at pace {i}" for i in range(8)],
    }
    optimizer = torch.optim.Adam([p for p in module.parameters() if p.requires_grad], lr=3e-3)
    module.train()
    for _ in range(300):
        loss = module.diffusion_loss(batch)["loss"]
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    module.model.set_statistics(torch.zeros(FRAME_DIM), torch.full((FRAME_DIM,), 0.3))
    folder = tmp_path_factory.mktemp("smooth") / "model"
    return save_model(
        module.model, folder, extra={"diffusion": {"num_steps": 1000, "beta_start": 1e-4, "beta_end": 0.02}}
    )


def _velocity_jumps(data: torch.Tensor) -> np.ndarray:
    """|v[f] - v[f-1]| averaged over body joints, for f = 2..F-1 (index f-2)."""
    body = data.clone()
    body[:, SLICES["trans"]] = 0  # root translation is not what seams are judged by
    joints = joint_positions(body[None])[0][:, :22]
    velocity = joints[1:] - joints[:-1]
    return (velocity[1:] - velocity[:-1]).norm(dim=-1).mean(-1).numpy()


@pytest.mark.slow  # trains a small model for 300 steps first (minutes on a 2-core CPU)
def test_window_seams_are_no_rougher_than_window_interiors(smooth_model):
    pipe = MotionCraft.load(smooth_model, device="cpu")
    seconds, window, overlap = 8.0, 64, 16
    motion = pipe.generate(
        "a person sways at pace 3", seconds=seconds, seed=0, steps=20, window=window, overlap=overlap
    )
    assert motion.num_frames == 240
    jumps = _velocity_jumps(motion.data)
    windows = plan_windows([(0, 240)], window, overlap)
    seams = [w.start + w.known for w in windows[1:]]
    seam_jumps = [jumps[s - 2] for s in seams if 2 <= s < len(jumps) + 2]
    inside = np.delete(jumps, [s - 2 for s in seams])
    threshold = np.percentile(inside, 99)
    assert seam_jumps and max(seam_jumps) <= threshold, (seam_jumps, threshold)


def test_three_minutes_of_audio_give_5400_frames(model_dir, branch_dirs):
    pipe = MotionCraft.load(model_dir, branches=[branch_dirs["speech"]], device="cpu")
    sr = 16000
    t = np.arange(180 * sr) / sr
    audio = (0.3 * np.sin(2 * np.pi * 150 * t) * (0.55 + 0.45 * np.sin(2 * np.pi * 3 * t))).astype(np.float32)
    motion = pipe.generate(speech=(audio, sr), seed=0, steps=1)
    assert motion.num_frames == 5400
    assert torch.isfinite(motion.data).all()
    assert json.loads(motion.meta["generation"])["conditions"]["speech"]["kind"] == "array"


_PEAK = textwrap.dedent(
    """
    import resource, sys
    import numpy as np
    from motioncraft.generation import MotionCraft
    pipe = MotionCraft.load(sys.argv[1], device="cpu")
    pipe.generate("a person walks", seconds=2.0, steps=1)          # warm up: imports, caches, allocator
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    pipe.generate("a person walks", seconds=float(sys.argv[2]), steps=1)
    print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - base)
    """
)


@pytest.mark.slow  # two fresh processes generating 20 s and 180 s
def test_peak_memory_does_not_grow_with_length(model_dir):
    def growth(seconds: float) -> int:
        out = subprocess.run(
            [sys.executable, "-c", _PEAK, str(model_dir), str(seconds)],
            capture_output=True,
            text=True,
            timeout=300,
            check=True,
        )
        return int(out.stdout.strip().splitlines()[-1])  # KiB

    short, long = growth(20.0), growth(180.0)
    # 9x the frames: the output itself adds 160 s x 30 fps x 322 x 4 B ≈ 6 MB; windows keep the rest flat
    assert long - short < 64 * 1024, (short, long)
