"""End-to-end generation speed: a cold ``motioncraft generate`` of 10 s of motion, and where the time goes.

    python benchmarks/bench_generate.py [--model DIR] [--seconds 10] [--steps 50] [--sampler ddim] [--repeats 3]

Without ``--model`` a Tiny model (4 layers, 12x64, MiniLM text stack; untrained weights have the same
cost as trained ones) is written to a temporary folder. Prints:

* the wall time of the cold command (a new process: imports, model load, text encoding, sampling,
  npz export), best of ``--repeats``, with ``--steps`` and with a fifth of them (the fastest option);
* the cold command at the defaults (no ``--steps``/``--sampler``) against a cold ``python -c "import torch"``,
  interleaved (torch, generate, torch, ...), the median of ``--repeats`` each and their ratio (issue #18's
  target: at most 2x);
* an in-process breakdown: ``import motioncraft`` and ``motioncraft --help``, model load, text
  encoding, sampling, export;
* the sampling time with the documented speed options: fewer steps, ``precision="bf16"``, torch.compile.

The quality cost of the options is measured with ``motioncraft eval --steps N`` / ``--precision bf16``
(``benchmarks/RESULTS.md``).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def tiny_model(folder: Path) -> Path:
    import torch

    from motioncraft.checkpoints import save_model
    from motioncraft.models.config import BackboneConfig
    from motioncraft.models.text_to_motion import TextToMotionModel

    torch.manual_seed(0)
    text = {
        "backend": {"name": "minilm"},
        "width": 256,
        "num_layers": 2,
        "num_heads": 4,
        "dropout": 0.1,
        "ff_dim": 1024,
    }
    model = TextToMotionModel(BackboneConfig.named("tiny"), text)
    return save_model(
        model, folder / "tiny", extra={"diffusion": {"num_steps": 1000, "beta_start": 1e-4, "beta_end": 0.02}}
    )


def timed(fn, repeats: int = 1) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    return best, out


def cold_command(args: list[str], repeats: int) -> float:
    def once() -> None:
        subprocess.run(args, check=True, capture_output=True, text=True)

    return timed(once, repeats)[0]


def cold_against_torch(args: list[str], repeats: int) -> tuple[float, float]:
    """Medians of a cold ``import torch`` and of the cold command ``args``, run alternately (a shared machine's
    load then hits both alike)."""
    torch_times, command_times = [], []
    for _ in range(repeats):
        torch_times.append(cold_command([sys.executable, "-c", "import torch"], 1))
        command_times.append(cold_command(args, 1))
    return statistics.median(torch_times), statistics.median(command_times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", default=None, help="model bundle folder (default: a fresh Tiny model)")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--sampler", default="ddim", help="sampler of the --steps rows (default ddim)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--no-compile", action="store_true", help="skip the torch.compile measurement (slow first call)"
    )
    args = parser.parse_args()
    prompt = "a person walks forward and waves with the right hand"

    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        model = Path(args.model) if args.model else tiny_model(tmp_path)
        exe = [sys.executable, "-m", "motioncraft.cli.main"]
        t_import = cold_command([sys.executable, "-c", "import motioncraft"], args.repeats)
        t_help = cold_command([*exe, "--help"], args.repeats)
        t_torch = cold_command([sys.executable, "-c", "import torch"], args.repeats)
        out = tmp_path / "out"
        defaults = [
            *exe,
            "generate",
            "--model",
            str(model),
            "--text",
            prompt,
            "--seconds",
            str(args.seconds),
            "--format",
            "npz",
            "--device",
            "cpu",
            "--no-progress",
            "--overwrite",
            "--out",
            str(out),
        ]
        gen = [*defaults, "--steps", str(args.steps), "--sampler", args.sampler]
        t_cold = cold_command(gen, args.repeats)
        fast_steps = max(1, args.steps // 5)
        t_cold_fast = cold_command([*defaults, "--steps", str(fast_steps), "--sampler", args.sampler], args.repeats)
        t_torch_median, t_default_median = cold_against_torch(defaults, args.repeats)

        import torch

        import motioncraft

        t_load, pipe = timed(lambda: motioncraft.load(model, device="cpu"))
        if pipe.model.text_encoder.cache is not None:
            pipe.model.text_encoder.cache.clear()  # time a real encoding, not a cache hit
        t_text, _ = timed(lambda: pipe.model.encode_text([prompt]))

        def sample(steps: int = args.steps):
            return pipe.generate(prompt, seconds=args.seconds, steps=steps, seed=0)

        t_sample, motion = timed(sample, args.repeats)
        t_export, _ = timed(lambda: motion.save(tmp_path / "m.npz", convention="amass", overwrite=True))
        rows = [
            ("python -c 'import torch' (cold process)", t_torch),
            ("python -c 'import motioncraft' (cold process)", t_import),
            ("motioncraft --help (cold process)", t_help),
            (
                f"motioncraft generate {args.seconds:g} s, {args.steps} guided {args.sampler} steps (cold process, "
                "end to end)",
                t_cold,
            ),
            (f"motioncraft generate {args.seconds:g} s, --steps {fast_steps} (cold process, end to end)", t_cold_fast),
            ("  in process: load model + text encoder", t_load),
            ("  in process: encode the caption (frozen MiniLM + 2 layers)", t_text),
            (f"  in process: sample {round(args.seconds * 30)} frames (windows of {pipe.max_frames})", t_sample),
            ("  in process: write npz", t_export),
            (
                f"  option: {args.steps // 2} steps instead of {args.steps}",
                timed(lambda: sample(args.steps // 2), args.repeats)[0],
            ),
            (
                f"  option: {max(1, args.steps // 5)} steps",
                timed(lambda: sample(max(1, args.steps // 5)), args.repeats)[0],
            ),
        ]
        try:
            bf16 = timed(
                lambda: pipe.generate(prompt, seconds=args.seconds, steps=args.steps, precision="bf16"), args.repeats
            )
            rows.append(("  option: --precision bf16 (autocast)", bf16[0]))
        except RuntimeError as exc:
            rows.append((f"  option: bf16 autocast failed: {str(exc).splitlines()[0][:60]}", float("nan")))
        if not args.no_compile:
            backbone = pipe.model.backbone
            compiled = torch.compile(backbone, dynamic=True)
            pipe.model.backbone = compiled
            with contextlib.suppress(Exception):
                first, _ = timed(sample)
                rows.append(("  option: torch.compile, first call (compilation)", first))
                rows.append(("  option: torch.compile, warm", timed(sample, args.repeats)[0]))
            pipe.model.backbone = backbone

    threads = torch.get_num_threads()
    print(f"# generation speed, {os.cpu_count()} CPUs, torch {torch.__version__}, {threads} threads")
    print(f"{'what':<96} {'seconds':>8}")
    for name, value in rows:
        print(f"{name:<96} {value:8.2f}")
    print(
        f"cold generate {args.seconds:g} s at the defaults vs cold 'import torch', interleaved, median of "
        f"{args.repeats}: {t_default_median:.2f} s / {t_torch_median:.2f} s = {t_default_median / t_torch_median:.2f}x"
        " (target <= 2x)"
    )
    rt = args.seconds / t_cold
    print(
        f"real-time factor of the cold command: {rt:.2f}x (target >= 1: {args.seconds:g} s of motion in <= {args.seconds:g} s)"
    )


if __name__ == "__main__":
    main()
