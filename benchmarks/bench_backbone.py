"""Backbone benchmark: MotionCraft-Tiny vs an MDM-shaped plain transformer, fp32 eager on the CPU.

    python benchmarks/bench_backbone.py [--quick] [--threads 1,2] [--batches 1,8,32] [--repeats N]
                                        [--train] [--compile] [--bf16] [--sampling]

Measures, for a 196-frame clip and 77 text tokens, at each thread count of ``--threads``:
  * one GUIDED denoising step (conditional + unconditional rows batched as 2) of Tiny and of the
    MDM-shaped baseline as MDM runs it (1 condition token + 196 frames: the main row), with the
    274-token variant (77 text tokens in the sequence) as a labelled second row;
  * a large fp32 GEMM in the same process (the peak), analytic FLOPs of each model (``tiny_flops`` /
    ``mdm_flops``, checked against ``torch.utils.flop_counter``), achieved GFLOP/s and % of peak;
  * the per-sample cost of Tiny's guided step at each batch of ``--batches`` (and batch 32 unsplit,
    ``inference_rows=None``, to show what the backbone's row chunking saves);
  * optionally (at the first thread count): training samples/s at batch 32 of both models
    (``--train``; benchmarks/bench_train.py measures the real training step), ``torch.compile``
    and bf16 autocast gains, guided DDIM-50 vs DDPM-1000 for one clip (``--sampling``).
All timings interleave the models, repeat, and report medians (best beside); the machine may be shared.
"""

from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch import Tensor, nn
from torch.utils.flop_counter import FlopCounterMode

from motioncraft.models import BackboneConfig, MotionCraftBackbone, count_parameters, sinusoidal_embedding
from motioncraft.motion.layout import FRAME_DIM, NUM_PARTS

FRAMES = 196
TEXT_TOKENS = 77
TEXT_DIM = 512


# -- the baseline -------------------------------------------------------------------------------
class MDMShaped(nn.Module):
    """A plain transformer encoder shaped like MDM: 8 layers, width 512, 4 heads, FF 1024, GELU.

    As MDM runs (``text_tokens=False``, the main baseline): sequence = [one condition token ; 196 frame
    tokens] (197 tokens), the condition token = timestep embedding + a projection of the sentence's
    text state (zero for an unconditional row). ``text_tokens=True`` is the heavier variant that puts
    the 77 projected text tokens into the sequence (274 tokens, padding masked); it is reported as a
    labelled second row only. ``nn.TransformerEncoder`` with ``batch_first`` runs its fused inference
    fast path in eval mode.
    """

    def __init__(
        self,
        width: int = 512,
        ff: int = 1024,
        layers: int = 8,
        heads: int = 4,
        text_dim: int = TEXT_DIM,
        text_tokens: bool = False,
    ):
        super().__init__()
        self.width, self.text_tokens = width, text_tokens
        self.frame_in = nn.Linear(FRAME_DIM, width)
        self.text_in = nn.Linear(text_dim, width)
        self.time_mlp = nn.Sequential(nn.Linear(width, width), nn.SiLU(), nn.Linear(width, width))
        self.pos = nn.Parameter(torch.randn(1 + TEXT_TOKENS + FRAMES, width) * 0.02)
        layer = nn.TransformerEncoderLayer(width, heads, ff, dropout=0.0, activation="gelu", batch_first=True)
        self.encoder = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
        self.frame_out = nn.Linear(width, FRAME_DIM)

    def forward(self, x_t: Tensor, t: Tensor, text: Tensor, text_mask: Tensor) -> Tensor:
        b, f, _ = x_t.shape
        t_tok = self.time_mlp(sinusoidal_embedding(t, self.width))[:, None]
        if not self.text_tokens:
            # MDM: one token = timestep + sentence embedding (CLIP's pooled state; here the first token's)
            sentence = self.text_in(text[:, 0]) * text_mask.any(dim=1, keepdim=True).to(text.dtype)
            h = torch.cat([t_tok + sentence[:, None], self.frame_in(x_t)], dim=1)
            return self.frame_out(self.encoder(h + self.pos[: h.shape[1]])[:, -f:])
        h = torch.cat([t_tok, self.text_in(text), self.frame_in(x_t)], dim=1)
        h = h + self.pos[: h.shape[1]]
        pad = torch.cat([text_mask.new_zeros(b, 1), ~text_mask, text_mask.new_zeros(b, f)], dim=1)
        return self.frame_out(self.encoder(h, src_key_padding_mask=pad)[:, -f:])


# -- analytic FLOPs (1 multiply-add = 2 FLOPs) -----------------------------------------------------
def tiny_flops(c: BackboneConfig, batch: int, frames: int = FRAMES, text: int = TEXT_TOKENS) -> dict[str, int]:
    """Matmul FLOPs of one backbone forward pass, as executed, split into dense layers and attention.

    T = B·F·N part tokens (N = 12), S = ceil(F/p) patch tokens per part, L text tokens. Per block:
      static graph   2·T·D² (W_s) + 2·B·F·N²·D (Â_s mixing)
      dynamic graph  8·T·D² (qkv + out)            attention 4·B·F·N²·D
      temporal       2·B·S·N·pD·3D + 2·B·S·N·D·pD (qkv, out) + 4·B·L·D_text·D (text k, v)
                                                    attention 4·B·N·S·(S+L)·D
      stylization    2 x (2·T·D² + 2·B·D_time·2ND)
      feed-forward   4·T·D·FF   (or MoE: 2·T·D·E router + top_k·4·T·D·H experts)
    plus the part encoder and decoder (one dense GEMM each, 2·B·F·322·N·D), the timestep MLP
    (4·B·D_time²) and, with moe_placement="last", one MoE after the last block.
    """
    n, d, p = NUM_PARTS, c.part_dim, c.temporal_patch
    t_tok = batch * frames * n
    s = -(-frames // p)
    length = text if c.temporal_text else 0
    dense = attention = 0
    if c.static_graph:
        dense += 2 * t_tok * d * d + 2 * batch * frames * n * n * d
    if c.dynamic_graph:
        dense += 8 * t_tok * d * d
        attention += 4 * batch * frames * n * n * d
    dense += 2 * batch * s * n * (p * d) * 3 * d + 2 * batch * s * n * d * (p * d) + 4 * batch * length * c.text_dim * d
    attention += 4 * batch * n * s * (s + length) * d
    dense += 2 * (2 * t_tok * d * d + 2 * batch * c.time_embed_dim * 2 * n * d)
    moe = 2 * t_tok * d * c.num_experts + c.top_k * 4 * t_tok * d * c.expert_dim
    dense += moe if c.moe_placement == "every" else 4 * t_tok * d * c.ff_dim
    dense, attention = c.num_layers * dense, c.num_layers * attention
    dense += 2 * (2 * batch * frames * FRAME_DIM * n * d) + 4 * batch * c.time_embed_dim * c.time_embed_dim
    if c.moe_placement == "last":
        dense += moe
    return {"dense": dense, "attention": attention, "total": dense + attention}


def mdm_flops(m: MDMShaped, batch: int, frames: int = FRAMES, text: int = TEXT_TOKENS) -> dict[str, int]:
    """S tokens of width d (S = 1 + F, or 1 + L + F with the text tokens in the sequence): per layer
    8·S·d² (qkv, out) + 4·S·d·FF dense and 4·S²·d attention, plus the input/output linears 4·F·322·d,
    the text projection (2·512·d for the one sentence state, 2·L·512·d for L tokens) and the timestep MLP 4·d²."""
    d = m.width
    ff = m.encoder.layers[0].linear1.out_features
    layers = len(m.encoder.layers)
    projected = text if m.text_tokens else 1
    s = 1 + frames + (text if m.text_tokens else 0)
    dense = batch * (
        layers * (8 * s * d * d + 4 * s * d * ff)
        + 4 * frames * FRAME_DIM * d
        + 2 * projected * TEXT_DIM * d
        + 4 * d * d
    )
    attention = batch * layers * 4 * s * s * d
    return {"dense": dense, "attention": attention, "total": dense + attention}


def counted_flops(fn: Callable[[], object]) -> int:
    """FLOPs seen by ``torch.utils.flop_counter`` (it does not count the CPU flash-attention kernel)."""
    with FlopCounterMode(display=False) as counter:
        fn()
    return counter.get_total_flops()


def tune_malloc() -> bool:
    """Keep freed memory in glibc's heap instead of returning it to the OS.

    Eager PyTorch on CPU allocates fresh activation buffers every op; with glibc's default thresholds
    large buffers are mmap-ed and page-faulted anew each time, which costs more than the small GEMMs
    of a 64-wide model. Same effect as ``MALLOC_MMAP_THRESHOLD_``/``MALLOC_TRIM_THRESHOLD_`` (or jemalloc).
    """
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        m_trim_threshold, m_top_pad, m_mmap_threshold = -1, -2, -3
        settings = ((m_mmap_threshold, 32 << 20), (m_trim_threshold, (1 << 31) - 1), (m_top_pad, 256 << 20))
        return all(libc.mallopt(option, value) == 1 for option, value in settings)
    except (OSError, AttributeError):
        return False


# -- timing helpers -------------------------------------------------------------------------------
@dataclass
class Timing:
    wall: list[float]
    cpu: list[float]

    @property
    def best(self) -> float:
        return min(self.wall)

    @property
    def median(self) -> float:
        return statistics.median(self.wall)

    @property
    def best_cpu(self) -> float:
        return min(self.cpu)


def interleaved(fns: dict[str, Callable[[], object]], repeats: int, warmup: int = 1) -> dict[str, Timing]:
    """Time each function ``repeats`` times, alternating between them so load changes hit all alike.

    Records wall time and this process's CPU time (on a shared machine the CPU time of a 1-thread run
    is the steadier number).
    """
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    out = {name: Timing([], []) for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            cpu, wall = time.process_time(), time.perf_counter()
            fn()
            out[name].wall.append(time.perf_counter() - wall)
            out[name].cpu.append(time.process_time() - cpu)
    return out


def guided_inputs(batch: int, gen: torch.Generator) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """``batch`` samples as 2·batch rows: conditional rows, then unconditional rows (all text masked)."""
    x = torch.randn(batch, FRAMES, FRAME_DIM, generator=gen).repeat(2, 1, 1)
    t = torch.randint(0, 1000, (batch,), generator=gen).repeat(2)
    text = torch.randn(batch, TEXT_TOKENS, TEXT_DIM, generator=gen).repeat(2, 1, 1)
    mask = torch.ones(2 * batch, TEXT_TOKENS, dtype=torch.bool)
    mask[batch:] = False
    return x, t, text, mask


def mdm_mask(mask: Tensor) -> Tensor:
    # nn.MultiheadAttention's fast path refuses rows whose keys are all masked: keep one text token
    mask = mask.clone()
    mask[:, 0] = True
    return mask


def train_step_fn(model: nn.Module, batch: int, gen: torch.Generator, mdm: bool) -> Callable[[], None]:
    opt = torch.optim.Adam(model.parameters(), lr=2e-4)
    x0 = torch.randn(batch, FRAMES, FRAME_DIM, generator=gen)
    x_t = x0 + torch.randn(x0.shape, generator=gen)
    t = torch.randint(0, 1000, (batch,), generator=gen)
    text = torch.randn(batch, TEXT_TOKENS, TEXT_DIM, generator=gen)
    mask = torch.ones(batch, TEXT_TOKENS, dtype=torch.bool)

    def step() -> None:
        opt.zero_grad(set_to_none=True)
        pred = model(x_t, t, text, mask)
        loss = (pred - x0).square().mean()
        if not mdm:
            loss = loss + 0.01 * model.aux_loss
        loss.backward()
        opt.step()

    return step


def sampler_timing(tiny: MotionCraftBackbone, gen: torch.Generator, ddpm_steps: int) -> str:
    """Wall time of one clip sampled by guided DDIM-50 and by guided DDPM (``ddpm_steps`` of 1000; scaled if fewer)."""
    from motioncraft.diffusion import ClassifierFreeGuidance, DDIMSampler, GaussianDiffusion

    diffusion = GaussianDiffusion()
    text = torch.randn(1, TEXT_TOKENS, TEXT_DIM, generator=gen)

    def conditioned(x_t: Tensor, t: Tensor, active: dict[str, Tensor]) -> Tensor:
        rows = x_t.shape[0]
        mask = active["text"][:, None].expand(rows, TEXT_TOKENS)
        return tiny(x_t, t, text.expand(rows, -1, -1), mask)

    guided = ClassifierFreeGuidance(conditioned, {"text": 2.5})
    shape = (1, FRAMES, FRAME_DIM)
    with torch.inference_mode():
        start = time.perf_counter()
        DDIMSampler(diffusion, num_steps=50).sample(guided, shape, generator=0)
        ddim = time.perf_counter() - start
        start = time.perf_counter()
        _ddpm_prefix(diffusion, guided, shape, ddpm_steps)
        ddpm = (time.perf_counter() - start) * (1000 / ddpm_steps)
    label = "measured" if ddpm_steps == 1000 else f"{ddpm_steps} of 1000 steps measured, scaled"
    return f"sampling one {FRAMES}-frame clip, guided: DDIM-50 {ddim:.2f} s vs DDPM-1000 {ddpm:.1f} s ({label}); {ddpm / ddim:.0f}x"


def _ddpm_prefix(diffusion, guided, shape, steps: int) -> None:
    """Run the first ``steps`` reverse steps of full 1000-step DDPM (each costs the same)."""
    from motioncraft.diffusion import DDPMSampler

    sampler = DDPMSampler(diffusion)
    x = torch.randn(shape, generator=torch.Generator().manual_seed(0))
    for index in range(999, 999 - steps, -1):
        t = torch.full((shape[0],), index, dtype=torch.long)
        x = sampler.step(x, guided(x, t), index, None)


# -- main -----------------------------------------------------------------------------------------
def _ints(text: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None
    if not values or min(values) < 0:
        raise argparse.ArgumentTypeError(f"expected comma-separated non-negative integers, got {text!r}")
    return values


def guided_step_table(tiny, models: dict[str, tuple[str, nn.Module]], repeats: int, quick: bool) -> dict:
    """Interleaved guided steps of every model and the GEMM peak, printed as one table."""
    gen = torch.Generator().manual_seed(0)
    x, t, text, mask = guided_inputs(1, gen)
    m_mask = mdm_mask(mask)
    n = 1024 if quick else 2048
    a, b = torch.randn(n, n), torch.randn(n, n)
    fns: dict[str, Callable[[], object]] = {"gemm": lambda: torch.mm(a, b), "tiny": lambda: tiny(x, t, text, mask)}
    for key, (_, model) in models.items():
        fns[key] = lambda model=model: model(x, t, text, m_mask)
    with torch.inference_mode():
        times = interleaved(fns, repeats, warmup=2)
    peak = 2 * n**3 / times["gemm"].median
    peak_cpu = 2 * n**3 / times["gemm"].best_cpu
    flops = {"tiny": tiny_flops(tiny.config, 2), **{k: mdm_flops(m, 2) for k, (_, m) in models.items()}}
    print(
        f"fp32 GEMM peak (torch.mm {n}^3, {repeats} repeats): {peak / 1e9:.1f} GFLOP/s by median wall time, "
        f"{peak_cpu / 1e9:.1f} by best CPU time"
    )
    print("  guided step (1 sample = 2 rows)         median ms   best  cpu ms   GFLOP   GFLOP/s  % peak  (by CPU time)")
    labels = {"tiny": "MotionCraft-Tiny", **{k: label for k, (label, _) in models.items()}}
    for key, label in labels.items():
        tm, fl = times[key], flops[key]
        rate, rate_cpu = fl["total"] / tm.median, fl["total"] / tm.best_cpu
        print(
            f"  {label:<38} {tm.median * 1e3:8.1f} {tm.best * 1e3:7.1f} {tm.best_cpu * 1e3:7.1f} "
            f"{fl['total'] / 1e9:7.2f} {rate / 1e9:8.1f} {100 * rate / peak:6.1f}%  ({100 * rate_cpu / peak_cpu:.1f}%)"
        )
    for key, label in labels.items():
        if key != "tiny":
            print(
                f"  Tiny / {label}: {times['tiny'].median / times[key].median:.2f} (median wall), "
                f"{times['tiny'].best_cpu / times[key].best_cpu:.2f} (best CPU time); "
                f"FLOPs ratio {flops['tiny']['total'] / flops[key]['total']:.2f}"
            )
    return {"times": times, "peak": peak}


def batch_table(tiny: MotionCraftBackbone, batches: list[int], repeats: int, unsplit: bool) -> None:
    """Per-sample guided-step cost of Tiny at each batch size (2·batch rows per call), interleaved."""
    gen = torch.Generator().manual_seed(1)
    fns: dict[str, Callable[[], object]] = {}
    for batch in batches:
        inputs = guided_inputs(batch, gen)
        fns[f"batch {batch}"] = lambda inputs=inputs: tiny(*inputs)
    if unsplit and 32 in batches:
        inputs32 = guided_inputs(32, gen)

        def whole() -> None:
            rows, tiny.inference_rows = tiny.inference_rows, None
            try:
                tiny(*inputs32)
            finally:
                tiny.inference_rows = rows

        fns["batch 32, unsplit"] = whole
    with torch.inference_mode():
        times = interleaved(fns, repeats, warmup=1)
    base = times[f"batch {batches[0]}"].median / batches[0]
    print(f"  per-sample guided step (inference_rows={tiny.inference_rows})   median ms  vs batch {batches[0]}")
    for name, tm in times.items():
        batch = int(name.split()[1].rstrip(","))
        per = tm.median / batch
        print(f"  {name:<28} {per * 1e3:8.1f}   {per / base:5.2f}x")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__
    )
    ap.add_argument("--quick", action="store_true", help="few repeats, a 1024^3 GEMM, batches 1 and 8 only")
    ap.add_argument(
        "--threads",
        type=_ints,
        default=[1, 2],
        help="comma-separated torch intra-op thread counts (0 = torch's default)",
    )
    ap.add_argument("--batches", type=_ints, default=None, help="guided batch sizes for the per-sample table (1,8,32)")
    ap.add_argument("--repeats", type=int, default=None, help="interleaved repeats (default 7, --quick 3)")
    ap.add_argument("--no-unsplit", action="store_true", help="skip the batch-32 row without row chunking")
    ap.add_argument("--no-malloc-tuning", action="store_true", help="keep glibc's default malloc thresholds")
    ap.add_argument("--train", action="store_true", help="also time training steps of both models at batch 32")
    ap.add_argument("--compile", action="store_true", help="also time torch.compile(Tiny)")
    ap.add_argument("--bf16", action="store_true", help="also time bf16 autocast")
    ap.add_argument("--sampling", action="store_true", help="also time guided DDIM-50 vs DDPM-1000 for one clip")
    args = ap.parse_args(argv)
    tuned = False if args.no_malloc_tuning else tune_malloc()
    repeats = args.repeats or (3 if args.quick else 7)
    batches = args.batches or ([1, 8] if args.quick else [1, 8, 32])
    gen = torch.Generator().manual_seed(0)
    torch.manual_seed(0)

    config = BackboneConfig.named("tiny")
    tiny = MotionCraftBackbone(config).eval()
    models = {
        "mdm": ("MDM-shaped, 1 cond + 196 frames", MDMShaped().eval()),
        "mdm274": ("(MDM-shaped, 77 text + 196 frames)", MDMShaped(text_tokens=True).eval()),
    }
    mdm = models["mdm"][1]
    print(f"torch {torch.__version__}, fp32 eager, malloc tuning {'on' if tuned else 'off'}")
    print(
        f"clip: {FRAMES} frames; text: {TEXT_TOKENS} token states of width {TEXT_DIM} "
        "(conditional row: all real; unconditional row: all masked)"
    )
    print(
        f"parameters: Tiny backbone {count_parameters(tiny) / 1e6:.2f}M, MDM-shaped {count_parameters(mdm) / 1e6:.2f}M"
    )
    x, t, text, mask = guided_inputs(1, gen)
    with torch.no_grad():
        counted = {"tiny": counted_flops(lambda: tiny(x, t, text, mask))}
        for key, (_, model) in models.items():
            model.train()  # the eval fast path is one fused op the FLOP counter cannot see
            counted[key] = counted_flops(lambda model=model: model(x, t, text, mdm_mask(mask)))
            model.eval()
    analytic = {"tiny": tiny_flops(config, 2), **{k: mdm_flops(m, 2) for k, (_, m) in models.items()}}
    print(
        "FLOPs per guided step, counted by torch.utils.flop_counter / analytic (GFLOP): "
        + ", ".join(f"{k} {counted[k] / 1e9:.2f}/{analytic[k]['total'] / 1e9:.2f}" for k in counted)
        + " (the counter misses the CPU flash-attention kernel)"
    )

    for threads in args.threads:
        if threads:
            torch.set_num_threads(threads)
        print(f"\n== {torch.get_num_threads()} thread(s) ==")
        guided_step_table(tiny, models, repeats, args.quick)
        batch_table(tiny, batches, max(2, repeats // 2), unsplit=not args.no_unsplit and not args.quick)
    if args.threads[0]:
        torch.set_num_threads(args.threads[0])

    if args.train:
        train_batch = 8 if args.quick else 32
        tiny.train()
        mdm.train()
        train = {
            "tiny": train_step_fn(tiny, train_batch, gen, mdm=False),
            "mdm": train_step_fn(mdm, train_batch, gen, mdm=True),
        }
        tt = interleaved(train, 2)
        print(
            f"\ntraining, batch {train_batch} (forward + backward + Adam, x0 MSE loss), {torch.get_num_threads()} thread(s)"
        )
        for name, tm in tt.items():
            print(f"  {name:<5} {tm.median:6.2f} s/step  {train_batch / tm.median:6.1f} samples/s")
        tiny.eval()
        mdm.eval()

    if args.compile:
        compiled = torch.compile(tiny)
        with torch.inference_mode():
            start = time.perf_counter()
            compiled(x, t, text, mask)
            warm = time.perf_counter() - start
            ct = interleaved({"c": lambda: compiled(x, t, text, mask), "e": lambda: tiny(x, t, text, mask)}, repeats)
        print(
            f"\ntorch.compile (first call {warm:.0f} s): {ct['c'].median * 1e3:.1f} ms vs eager {ct['e'].median * 1e3:.1f} ms "
            f"({ct['e'].median / ct['c'].median:.2f}x)"
        )
    if args.bf16:

        def bf16() -> None:
            with torch.autocast("cpu", dtype=torch.bfloat16):
                tiny(x, t, text, mask)

        with torch.inference_mode():
            bt = interleaved({"bf16": bf16, "fp32": lambda: tiny(x, t, text, mask)}, repeats)
        print(
            f"\nbf16 autocast: {bt['bf16'].median * 1e3:.1f} ms vs fp32 {bt['fp32'].median * 1e3:.1f} ms "
            f"({bt['fp32'].median / bt['bf16'].median:.2f}x)"
        )
    if args.sampling:
        print("\n" + sampler_timing(tiny, gen, ddpm_steps=100 if args.quick else 1000))


if __name__ == "__main__":
    main()
