"""Where a guided step of the default Tiny backbone spends its time: torch.profiler's top operators.

    python benchmarks/profile_backbone.py [--batches 1,32] [--threads 1] [--steps 3] [--top 12] [--unsplit]

For each guided batch (2·batch rows: conditional + unconditional, 196 frames, 77 text tokens) prints the
operators by self CPU time with their call counts and share of the step, after warm-up steps.
``--unsplit`` turns the backbone's CPU row chunking off (``inference_rows=None``) to show what a
whole large batch costs.
"""

from __future__ import annotations

import argparse

import torch
from bench_backbone import guided_inputs, tune_malloc
from torch.profiler import ProfilerActivity, profile

from motioncraft.models import BackboneConfig, MotionCraftBackbone


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__
    )
    ap.add_argument("--batches", default="1,32", help="comma-separated guided batch sizes (default 1,32)")
    ap.add_argument("--threads", type=int, default=1, help="torch intra-op threads (default 1)")
    ap.add_argument("--steps", type=int, default=3, help="profiled steps per batch (default 3)")
    ap.add_argument("--top", type=int, default=12, help="operators to list (default 12)")
    ap.add_argument("--unsplit", action="store_true", help="run large batches whole (inference_rows=None)")
    args = ap.parse_args(argv)
    tune_malloc()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    model = MotionCraftBackbone(BackboneConfig()).eval()
    if args.unsplit:
        model.inference_rows = None
    for batch in (int(b) for b in args.batches.split(",")):
        inputs = guided_inputs(batch, torch.Generator().manual_seed(0))
        with torch.inference_mode():
            model(*inputs)
            with profile(activities=[ProfilerActivity.CPU]) as prof:
                for _ in range(args.steps):
                    model(*inputs)
        events = sorted(prof.key_averages(), key=lambda e: e.self_cpu_time_total, reverse=True)
        total = sum(e.self_cpu_time_total for e in events)
        print(
            f"\nguided batch {batch} ({2 * batch} rows), {torch.get_num_threads()} thread(s), "
            f"inference_rows={model.inference_rows}: {total / 1e3 / args.steps:.1f} ms per step under the profiler"
        )
        print(f"  {'operator':<48} {'calls/step':>10} {'ms/step':>8} {'share':>6}")
        for e in events[: args.top]:
            print(
                f"  {e.key[:48]:<48} {e.count // args.steps:>10} {e.self_cpu_time_total / 1e3 / args.steps:8.1f} "
                f"{100 * e.self_cpu_time_total / total:5.1f}%"
            )


if __name__ == "__main__":
    main()
