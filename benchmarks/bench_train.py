"""Training throughput: samples/s and peak memory of the real text-to-motion training step.

    python benchmarks/bench_train.py [--sizes tiny,small] [--modes fp32,bf16] [--batch 32] [--frames 196]
                                     [--steps 3] [--threads N] [--device cpu|cuda]

One step = ``TextToMotionTraining.diffusion_loss`` (text encoding with the bundled MiniLM backend and its
trainable layers, noising, the backbone, x0 + velocity + MoE losses), ``backward`` and an Adam step from
``adam_with_cosine`` (the optimiser ``configure_optimizers`` returns) — what ``motioncraft fit`` runs per
batch, without the Lightning loop. The batch is synthetic (random normalised motion, a caption per row,
10 % condition dropout as in training). Modes: ``fp32``; ``bf16`` (``torch.autocast`` bf16 around the loss);
``compile`` (``torch.compile`` of the backbone; the first steps compile, slow on a CPU, so add it only when
you can wait). Each (size, mode) runs in its own subprocess, so peak memory is that run's alone: on a GPU
``torch.cuda.max_memory_allocated`` over the steps, on the CPU the process's peak resident set
(``ru_maxrss``) minus its peak before the first step (model, optimiser and batch built), i.e. activations,
gradients, Adam state and the allocator's cache.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

MODES = ("fp32", "bf16", "compile")


def run_one(size: str, mode: str, batch: int, frames: int, steps: int, device: str) -> dict[str, float]:
    """Time ``steps`` training steps (after one warm-up step) of ``size`` in ``mode``; returns the figures."""
    import torch

    from motioncraft.training.optim import adam_with_cosine
    from motioncraft.training.text_to_motion import TextToMotionTraining

    torch.manual_seed(0)
    module = TextToMotionTraining(size=size).to(device).train()
    if mode == "compile":
        module.model.backbone.compile()
    hp = module.hparams
    optimizer = adam_with_cosine(module, hp.lr, hp.min_lr, hp.weight_decay, hp.warmup_steps, 1000)["optimizer"]
    gen = torch.Generator().manual_seed(0)
    words = ["a person walks forward", "someone waves both hands", "a man jumps", "a woman turns around and sits"]
    batch_data = {
        "motion": torch.randn(batch, frames, 322, generator=gen).to(device),
        "present": torch.ones(batch, 322, dtype=torch.bool, device=device),
        "frame_mask": torch.ones(batch, frames, dtype=torch.bool, device=device),
        "caption": [words[i % len(words)] for i in range(batch)],
    }
    batch_data["frame_mask"][1::2, frames - frames // 4 :] = False  # shorter clips padded, as the loader does

    def step() -> None:
        optimizer.zero_grad(set_to_none=True)
        with torch.autocast(device_type=device, dtype=torch.bfloat16, enabled=mode == "bf16"):
            loss = module.diffusion_loss(batch_data)["loss"]
        loss.backward()
        optimizer.step()

    def sync() -> None:
        if device == "cuda":
            torch.cuda.synchronize()

    if device == "cuda":
        torch.cuda.reset_peak_memory_stats()
    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    start = time.perf_counter()
    step()
    sync()
    first = time.perf_counter() - start
    start = time.perf_counter()
    for _ in range(steps):
        step()
    sync()
    elapsed = time.perf_counter() - start
    if device == "cuda":
        peak_mb = torch.cuda.max_memory_allocated() / 2**20
    else:  # ru_maxrss is in KiB on Linux
        peak_mb = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss_before) / 1024
    return {
        "samples_per_s": batch * steps / elapsed,
        "s_per_step": elapsed / steps,
        "first_step_s": first,
        "peak_mb": peak_mb,
        "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def _list(text: str) -> list[str]:
    return [v.strip() for v in text.split(",") if v.strip()]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__
    )
    ap.add_argument("--sizes", type=_list, default=["tiny", "small"], help="comma-separated backbone sizes")
    ap.add_argument("--modes", type=_list, default=["fp32", "bf16"], help=f"comma-separated, of {', '.join(MODES)}")
    ap.add_argument("--batch", type=int, default=32, help="clips per step (default 32)")
    ap.add_argument("--frames", type=int, default=196, help="frames per clip (default 196)")
    ap.add_argument("--steps", type=int, default=3, help="timed steps after one warm-up step (default 3)")
    ap.add_argument("--threads", type=int, default=0, help="torch intra-op threads (0 = torch's default)")
    ap.add_argument("--device", default=None, help="cpu or cuda (default: cuda when available)")
    ap.add_argument("--one", nargs=2, metavar=("SIZE", "MODE"), help=argparse.SUPPRESS)  # the child process
    args = ap.parse_args(argv)
    import torch

    device = args.device or ("cuda" if torch.cuda.is_available() else "cpu")
    bad = [m for m in args.modes if m not in MODES]
    if bad:
        ap.error(f"unknown mode(s) {', '.join(bad)}; expected some of {', '.join(MODES)}")
    if args.threads:
        torch.set_num_threads(args.threads)
    if args.one:
        size, mode = args.one
        print(json.dumps(run_one(size, mode, args.batch, args.frames, args.steps, device)))
        return
    where = torch.cuda.get_device_name() if device == "cuda" else f"CPU, {torch.get_num_threads()} thread(s)"
    print(f"torch {torch.__version__}, {where}; batch {args.batch} x {args.frames} frames, {args.steps} timed steps")
    print(f"  {'size':<6} {'mode':<8} {'samples/s':>9} {'s/step':>7} {'1st step s':>10} {'peak MB':>8}")
    for size in args.sizes:
        for mode in args.modes:
            cmd = [sys.executable, __file__, "--one", size, mode, "--batch", str(args.batch)]
            cmd += ["--frames", str(args.frames), "--steps", str(args.steps), "--device", device]
            cmd += ["--threads", str(args.threads)]
            done = subprocess.run(cmd, capture_output=True, text=True, check=False)
            if done.returncode:
                reason = (done.stderr.strip().splitlines() or ["no output"])[-1]
                print(f"  {size:<6} {mode:<8} failed: {reason}")
                continue
            r = json.loads(done.stdout.strip().splitlines()[-1])
            print(
                f"  {size:<6} {mode:<8} {r['samples_per_s']:9.2f} {r['s_per_step']:7.2f} "
                f"{r['first_step_s']:10.1f} {r['peak_mb']:8.0f}"
            )


if __name__ == "__main__":
    main()
