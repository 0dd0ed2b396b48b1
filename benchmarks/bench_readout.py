"""Does the denoiser use its input? x̂₀ error of a model on real training windows at each noise level.

    python benchmarks/bench_readout.py --data OUT/data/synth --model OUT/runs/t2m/model [--model OTHER …] \\
        [--frames 120] [--windows 48] [--seed 1]

Noises ``--windows`` training windows of ``--frames`` frames (with their own captions) to each timestep ``t``, runs
the model once and prints the mean squared error of its ``x̂₀`` in the model's normalised units over the values the
dataset has: all of it ("mse") and its frame-to-frame part ("high-pass", the MSE of the error's first differences:
noise the model lets through). Beside it, the same for the *identity readout* ``x_t / √ᾱ_t``, the answer of a model
that only rescales its input. A model worse than the identity at a small ``t`` does not use what ``x_t`` already
holds, and the last sampling steps replace the motion's detail by its own guess (benchmarks/RESULTS.md, "The last
steps damp the legs").
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

TIMESTEPS = (0, 20, 100, 300, 600, 900)


def errors(estimate: torch.Tensor, x0: torch.Tensor, scored: torch.Tensor) -> tuple[float, float]:
    """MSE of ``estimate − x0`` over the ``scored`` values, and of its first frame differences."""
    error = estimate - x0
    high = error[:, 1:] - error[:, :-1]
    return float(error[scored].pow(2).mean()), float(high[scored[:, 1:] & scored[:, :-1]].pow(2).mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, required=True, help="dataset folder the model was trained on")
    parser.add_argument("--model", type=Path, action="append", required=True, help="stage-1 model folder (repeatable)")
    parser.add_argument("--frames", type=int, default=120, help="window length (default %(default)s)")
    parser.add_argument("--windows", type=int, default=48, help="training windows scored (default %(default)s)")
    parser.add_argument("--seed", type=int, default=1, help="which windows and noise (default %(default)s)")
    parser.add_argument("--timesteps", type=lambda s: [int(v) for v in s.split(",")], default=list(TIMESTEPS))
    args = parser.parse_args()

    from motioncraft.checkpoints.bundle import load_model
    from motioncraft.data.datamodule import MotionDataModule
    from motioncraft.diffusion import GaussianDiffusion

    data = MotionDataModule(
        data_dir=str(args.data),
        task="t2m",
        batch_size=args.windows,
        min_frames=args.frames,
        max_frames=args.frames,
        seed=args.seed,
    )
    data.setup("fit")
    assert data.stats is not None
    batch = next(iter(data.train_dataloader()))
    mean, std = torch.as_tensor(data.stats.mean), torch.as_tensor(data.stats.std)
    diffusion = GaussianDiffusion()
    print(
        f"# x̂₀ error per timestep: {len(batch['caption'])} training windows of {args.frames} frames, seed {args.seed}"
    )
    print()
    print("| model | t | mse | high-pass | identity x_t/√ᾱ: mse | high-pass |")
    print("|:--|--:|--:|--:|--:|--:|")
    for path in args.model:
        model = load_model(path).eval()
        x0, _ = model.encode_motion(batch["motion"] * std + mean, batch["present"])
        text = model.encode_text(list(batch["caption"]))
        scored = batch["present"][:, None, :].expand_as(x0) & batch["frame_mask"][..., None]
        for t in args.timesteps:
            steps = torch.full((x0.shape[0],), t)
            noise = torch.randn(x0.shape, generator=torch.Generator().manual_seed(args.seed * 1000 + t))
            x_t = diffusion.q_sample(x0, steps, noise)
            with torch.no_grad():
                mse, high = errors(model(x_t, steps, text, batch["frame_mask"]), x0, scored)
            identity_mse, identity_high = errors(x_t / diffusion.sqrt_alphas_cumprod[t].float(), x0, scored)
            print(f"| `{path}` | {t} | {mse:.4f} | {high:.4f} | {identity_mse:.4f} | {identity_high:.4f} |")


if __name__ == "__main__":
    main()
