"""Streaming generation against a live voice: latency per audio chunk, throughput, memory and seams.

    python benchmarks/bench_stream.py --model runs/t2m/model --branch runs/s2g-synth/branch \\
        [--minutes 10] [--chunk-seconds 1] [--steps 10] [--hop 30] [--lookahead pad] [--realtime]

Speech is the speech files of ``--audio`` (default: the 16 kHz ones under /work/shared/data/audio/speech, or
a synthetic syllable-rate signal when there are none) looped to ``--minutes``, fed in ``--chunk-seconds``
chunks to :class:`motioncraft.generation.streaming.MotionStream`. Without ``--realtime`` time is simulated:
chunk ``k`` arrives at ``(k + 1) * chunk`` seconds, its work starts when it has arrived and the previous
chunk's work is done and takes the measured compute time, so the latency (chunk end → its motion out)
includes any backlog; the same is computed with each chunk's CPU time (``time.process_time``) as its work,
what one unshared core would take (the machine may be shared). Prints:

* latency p50/p95/max over the chunks after the first window, how many took over 1 s, the three slowest chunks
  (index, latency, their own work, motion chunks they gave out), and the startup latency;
* throughput (audio seconds per compute second, × real time) and the most frames the motion lagged the audio;
* RSS before the first chunk, after the first 10 (warm), in the middle and at the end;
* seam vs interior jerk: the body joints' |v[f] - v[f-1]| of tests/generation/test_long.py at each chunk's
  first frame against the 99th percentile inside the chunks;
* ``--compare-seconds``: the look-ahead's edge effect, a stream with ``lookahead="pad"`` against one with
  ``"wait"`` (same windows and seed: they differ only by the provisional features);
* ``--quality-seconds``: the sanity metrics (motioncraft.evaluation.sanity) of a stream at ``--steps`` and at
  50 steps.
"""

from __future__ import annotations

import argparse
import glob
import json
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import torch

SPEECH_GLOB = "/work/shared/data/audio/speech/*_16k.wav"
RATE = 16000


def speech_chunks(files: list[str], seconds: float, chunk: float) -> Iterator[np.ndarray]:
    """``seconds`` of the files looped (or a synthetic voice), in chunks of ``chunk`` seconds."""
    from motioncraft.audio import load_audio

    clips = [load_audio(f, target_sr=RATE)[0] for f in files] or [synthetic_voice(20.0)]
    signal = np.concatenate(clips)
    size, total, position = round(chunk * RATE), round(seconds * RATE), 0
    while position < total:
        n = min(size, total - position)
        idx = (position + np.arange(n)) % len(signal)
        yield signal[idx].astype(np.float32)
        position += n


def synthetic_voice(seconds: float) -> np.ndarray:
    """Harmonics at a wandering pitch, gated by 4 Hz syllables with pauses."""
    t = np.arange(round(seconds * RATE)) / RATE
    pitch = 140 + 30 * np.sin(2 * np.pi * 0.3 * t)
    phase = 2 * np.pi * np.cumsum(pitch) / RATE
    voice = sum(np.sin(k * phase) / k for k in range(1, 6))
    gate = np.clip(np.sin(2 * np.pi * 4 * t), 0, None) * (np.sin(2 * np.pi * 0.25 * t) > -0.5)
    return (0.3 * voice * gate).astype(np.float32)


def rss_mb() -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def velocity_jumps(data: torch.Tensor) -> np.ndarray:
    """The long-sequence test's measure (tests/generation/test_long.py): |v[f] - v[f-1]| over body joints."""
    from motioncraft.motion.layout import SLICES
    from motioncraft.skeleton.fk import joint_positions

    body = data.clone()
    body[:, SLICES["trans"]] = 0
    joints = joint_positions(body[None])[0][:, :22]
    velocity = joints[1:] - joints[:-1]
    return (velocity[1:] - velocity[:-1]).norm(dim=-1).mean(-1).numpy()


def run_stream(pipe, args, seconds: float, *, steps: int, lookahead: str, keep: bool = False) -> dict:
    from motioncraft.generation.streaming import MotionStream

    stream = MotionStream(pipe, sample_rate=RATE, steps=steps, hop=args.hop, lookahead=lookahead, seed=args.seed)
    warm_up_s = None if args.no_warm_up else round(stream.warm_up(), 3)
    latencies, lag, compute_total = [], 0, 0.0
    seam, inside, previous = [], [], None
    kept: list[torch.Tensor] = []
    rss = {"before": rss_mb()}
    clock = cpu_clock = 0.0  # simulated: when the previous chunk's work was done (wall / CPU-time work)
    cpu_latencies, cpu_total = [], 0.0
    began = time.perf_counter()
    sizes_seen = set()
    chunk_work: list[tuple[int, float, float, int]] = []  # (chunk, latency, its own work, motions out)
    n_chunks = int(np.ceil(seconds / args.chunk_seconds))
    for k, samples in enumerate(speech_chunks(args.files, seconds, args.chunk_seconds)):
        arrival = (k + 1) * args.chunk_seconds if not args.realtime else None
        if args.realtime:
            time.sleep(max(0.0, began + (k + 1) * args.chunk_seconds - time.perf_counter()))
        t0, c0 = time.perf_counter(), time.process_time()
        motions = stream.push(samples)
        work, cpu_work = time.perf_counter() - t0, time.process_time() - c0
        compute_total += work
        cpu_total += cpu_work
        cpu_clock = max(arrival or 0.0, cpu_clock) + cpu_work
        if args.realtime:
            latency = time.perf_counter() - (began + (k + 1) * args.chunk_seconds)
        else:
            start = max(arrival, clock)
            clock = start + work
            latency = clock - arrival
        if motions:
            latencies.append(latency)
            cpu_latencies.append(cpu_clock - (arrival or 0.0))
            chunk_work.append((k, latency, work, len(motions)))
        spanned = round((k + 1) * args.chunk_seconds * 30)
        lag = max(lag, spanned - stream.frames_out) if stream.frames_out else lag
        for m in motions:
            data = m.data if previous is None else torch.cat([previous, m.data])
            jumps = velocity_jumps(data)
            if previous is not None:
                seam.append(float(jumps[0]))
                inside.extend(jumps[1:].tolist())
            else:
                inside.extend(jumps.tolist())
            previous = m.data[-2:]
            if keep:
                kept.append(m.data)
        if k == min(10, n_chunks // 4):  # warm: libraries loaded, first windows sampled
            rss["start"] = rss_mb()
        if k == n_chunks // 2:
            rss["middle"] = rss_mb()
        if k > 10:
            sizes_seen.add(tuple(sorted(stream.state_sizes().items())))
    t0 = time.perf_counter()
    last = stream.finish()
    compute_total += time.perf_counter() - t0
    if keep:
        kept.extend(m.data for m in last)
    rss["end"] = rss_mb()
    lat = np.array(latencies[1:]) if len(latencies) > 1 else np.array(latencies)
    cpu_lat = np.array(cpu_latencies[1:]) if len(cpu_latencies) > 1 else np.array(cpu_latencies)
    inside_arr = np.array(inside)
    return {
        "seconds": seconds,
        "steps": steps,
        "lookahead": lookahead,
        "hop": stream.hop,
        "window": stream.window,
        "warm_up_s": warm_up_s,
        "first_latency_s": round(latencies[0], 3) if latencies else None,
        "latency_p50_s": round(float(np.percentile(lat, 50)), 3),
        "latency_p95_s": round(float(np.percentile(lat, 95)), 3),
        "latency_max_s": round(float(lat.max()), 3),
        "chunks_over_1s": int((lat > 1.0).sum()),
        "slowest_chunks": [
            {"chunk": k, "latency_s": round(lt, 3), "work_s": round(w, 3), "motions": n}
            for k, lt, w, n in sorted(chunk_work[1:], key=lambda c: -c[1])[:3]
        ],
        "throughput_x_realtime": round(seconds / compute_total, 2),
        "cpu_time": {
            "latency_p50_s": round(float(np.percentile(cpu_lat, 50)), 3),
            "latency_p95_s": round(float(np.percentile(cpu_lat, 95)), 3),
            "latency_max_s": round(float(cpu_lat.max()), 3),
            "throughput_x_realtime": round(seconds / max(cpu_total, 1e-9), 2),
        },
        "max_lag_frames": int(lag),
        "rss_mb": {k: round(v, 1) for k, v in rss.items()},
        "state_max_after_10_chunks": {k: max(dict(s)[k] for s in sizes_seen) for k in dict(next(iter(sizes_seen)))}
        if sizes_seen
        else {},
        "seam_jerk_max": round(max(seam), 5) if seam else None,
        "seam_jerk_median": round(float(np.median(seam)), 5) if seam else None,
        "interior_jerk_p50": round(float(np.percentile(inside_arr, 50)), 5),
        "interior_jerk_p99": round(float(np.percentile(inside_arr, 99)), 5),
        "seams_above_interior_p99": int(sum(s > np.percentile(inside_arr, 99) for s in seam)),
        "seams": len(seam),
        "frames": stream.frames_out,
        "motion": torch.cat(kept) if keep else None,
    }


def feature_edge(args, seconds: float) -> dict:
    """Provisional (``pending``) features against the final ones for the same frames."""
    from motioncraft_speech.streaming import SpeechFeatureStream

    extractor = SpeechFeatureStream(RATE)
    final, provisional = [], {}
    for samples in speech_chunks(args.files, seconds, args.chunk_seconds):
        final.append(extractor.push(samples))
        done = extractor.frames_done
        for i, row in enumerate(extractor.pending()):
            provisional[done + i] = row
    final.append(extractor.finish())
    feats = np.concatenate(final)
    diffs = np.array([np.abs(feats[i] - row) for i, row in provisional.items() if i < len(feats)])
    return {
        "provisional_frames_per_chunk": round(len(provisional) / max(1, len(final) - 1), 2),
        "energy_abs_diff_mean_max": [round(float(diffs[:, 0].mean()), 4), round(float(diffs[:, 0].max()), 4)],
        "onset_abs_diff_mean_max": [round(float(diffs[:, 1].mean()), 4), round(float(diffs[:, 1].max()), 4)],
    }


def joints(data: torch.Tensor) -> torch.Tensor:
    from motioncraft.skeleton.fk import joint_positions

    return joint_positions(data[None])[0][:, :22]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", required=True)
    p.add_argument("--branch", required=True)
    p.add_argument("--audio", nargs="*", default=None, help="speech files (default: /work/shared/data speech)")
    p.add_argument("--minutes", type=float, default=10.0)
    p.add_argument("--chunk-seconds", type=float, default=1.0)
    p.add_argument("--steps", type=int, default=10)
    p.add_argument("--hop", type=int, default=30)
    p.add_argument("--lookahead", default="pad", choices=["pad", "wait"])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--realtime", action="store_true", help="pace chunks in real time instead of simulating")
    p.add_argument("--compare-seconds", type=float, default=60.0, help="pad vs wait over this much (0: skip)")
    p.add_argument("--quality-seconds", type=float, default=30.0, help="sanity at --steps vs 50 (0: skip)")
    p.add_argument(
        "--seam-fade", type=int, default=None, help="frames of the overlap fade (default: the pipeline's; 0: off)"
    )
    p.add_argument(
        "--no-warm-up", action="store_true", help="do not call MotionStream.warm_up() before the first chunk"
    )
    p.add_argument("--json", default=None, help="also write the figures to this file")
    args = p.parse_args()
    args.files = sorted(glob.glob(SPEECH_GLOB)) if args.audio is None else args.audio

    import motioncraft

    pipe = motioncraft.load(args.model, branches=[args.branch], device="cpu")
    if args.seam_fade is not None:
        pipe.seam_fade = args.seam_fade
    report: dict = {
        "seam_fade": pipe.seam_fade,
        "audio": [Path(f).name for f in args.files] or "synthetic",
        "torch_threads": torch.get_num_threads(),
    }
    main_run = run_stream(pipe, args, args.minutes * 60, steps=args.steps, lookahead=args.lookahead)
    main_run.pop("motion")
    report["stream"] = main_run
    print(json.dumps({"stream": main_run}), flush=True)
    if args.compare_seconds > 0:
        pad = run_stream(pipe, args, args.compare_seconds, steps=args.steps, lookahead="pad", keep=True)
        wait = run_stream(pipe, args, args.compare_seconds, steps=args.steps, lookahead="wait", keep=True)
        dist = (joints(pad.pop("motion")) - joints(wait.pop("motion"))).norm(dim=-1)
        report["lookahead"] = {
            "features": feature_edge(args, args.compare_seconds),
            "pad_vs_wait_joint_distance_m_mean_max": [round(float(dist.mean()), 4), round(float(dist.max()), 4)],
            "pad": {k: pad[k] for k in ("latency_p50_s", "latency_p95_s", "latency_max_s", "max_lag_frames")},
            "wait": {k: wait[k] for k in ("latency_p50_s", "latency_p95_s", "latency_max_s", "max_lag_frames")},
        }
        print(json.dumps({"lookahead": report["lookahead"]}), flush=True)
    if args.quality_seconds > 0:
        from motioncraft.evaluation.sanity import sanity_metrics, score_motions

        keys = sanity_metrics("speech")
        runs = {}
        for steps in (args.steps, 50):
            run = run_stream(pipe, args, args.quality_seconds, steps=steps, lookahead=args.lookahead, keep=True)
            runs[steps] = run.pop("motion")
        reference = score_motions([runs[50]], floor=0.0)
        report["quality"] = {
            f"steps_{s}": {
                k: (None if v is None else round(float(v), 4))
                for k, v in score_motions([m], floor=0.0, reference=reference).compute(keys)[0].items()
            }
            for s, m in runs.items()
        }
        print(json.dumps({"quality": report["quality"]}), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
