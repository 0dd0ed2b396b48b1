"""``motioncraft stream``: motion chunks that follow live audio (stdin PCM or a file read in chunks).

Each motion chunk is written to ``--out/chunk-NNNNNN.npz`` atomically (a reader never sees a half-written
file) and described by one JSON line on stdout: its file, first frame, frame count, the audio received
when it was written, the sampling time and the latency from the arrival of the audio that completed it.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO

from motioncraft.cli.errors import PROG
from motioncraft.cli.parsing import CommandParser
from motioncraft.errors import ConfigError, InputFileError, OutputExistsError

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.plugins.registry import Registry

#: sample rate of raw PCM on stdin when --sample-rate is not given
DEFAULT_PCM_RATE = 16000


def build_parser() -> argparse.ArgumentParser:
    p = CommandParser(
        prog=f"{PROG} stream",
        description="Generate motion continuously from live audio: raw PCM on stdin or a file read in chunks. "
        "Each window adds --hop new frames once their audio is in; a smaller hop lowers the latency and "
        "needs more sampling per second of audio.",
        epilog="example (a microphone's 16 kHz PCM): arecord -f S16_LE -c 1 -r 16000 | motioncraft stream "
        "--model runs/t2m/model --branch runs/BRANCH/branch --input - --steps 10 --hop 30 --out outputs/live",
    )
    p.add_argument("--model", required=True, help="model folder (…/model) or Hugging Face Hub id org/name[@revision]")
    p.add_argument("--branch", action="append", default=[], help="control-branch folder (…/branch); repeatable")
    p.add_argument(
        "--input",
        required=True,
        help="'-': raw PCM, signed 16-bit little-endian mono, on stdin at --sample-rate; or an audio file "
        "(read in --chunk-seconds chunks)",
    )
    p.add_argument(
        "--sample-rate",
        type=int,
        default=None,
        help=f"stdin's sample rate (default {DEFAULT_PCM_RATE}); for a file it must match the file's",
    )
    p.add_argument(
        "--modality", default=None, help="the streamed modality (default: the one --branch whose plugin can stream)"
    )
    p.add_argument("--text", default=None, help="caption held for the whole stream")
    p.add_argument("--chunk-seconds", type=float, default=1.0, help="audio read per chunk (default 1.0)")
    p.add_argument("--realtime", action="store_true", help="pace a file's chunks in real time (as a microphone)")
    p.add_argument("--window", type=int, default=None, help="window in frames (default: the branch's training window)")
    p.add_argument(
        "--hop", type=int, default=None, help="new frames per window (default: window - window // 4, as generate)"
    )
    p.add_argument(
        "--lookahead",
        default="wait",
        choices=["wait", "pad"],
        help="wait: a window waits for its last frames' feature look-ahead; pad: it uses them as at a signal's "
        "end, so motion is out as soon as the audio spans it (default wait)",
    )
    p.add_argument(
        "--first",
        default="hop",
        choices=["hop", "window"],
        help="first window: hop frames (motion after one hop of audio; default) or a full window (as generate)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--steps",
        type=int,
        default=None,
        help="sampling steps per window (default 10 DDIM steps; a distilled model: its own sampler and steps)",
    )
    p.add_argument("--sampler", default=None, choices=["ddim", "ddpm", "dpmpp", "consistency"])
    p.add_argument(
        "--npz-convention",
        default="amass",
        choices=["amass", "beat2", "mc"],
        help="chunk npz layout: amass (default), beat2 or mc (lossless)",
    )
    p.add_argument(
        "--out", required=True, help="output folder for the chunks (refused if it exists, unless --overwrite)"
    )
    p.add_argument("--overwrite", action="store_true", help="replace an existing output folder")
    p.add_argument("--device", default=None, help="cpu, cuda, … (default: cuda if available)")
    p.add_argument("--precision", default="fp32", choices=["fp32", "bf16"])
    return p


def main(argv: list[str], *, registry: Registry | None = None) -> int:
    """Run ``motioncraft stream``; ``registry`` is the command's plugin registry (default: discovered here)."""
    args = build_parser().parse_args(argv)
    if not args.chunk_seconds > 0:
        raise ConfigError(f"--chunk-seconds must be positive, got {args.chunk_seconds}")
    if args.sample_rate is not None and args.sample_rate <= 0:
        raise ConfigError(f"--sample-rate must be a positive number of samples per second, got {args.sample_rate}")
    out = Path(args.out)
    if out.exists() and not args.overwrite:
        raise OutputExistsError("exists; pass --overwrite to replace it", path=out)
    chunks, sample_rate = _chunks(args)

    import motioncraft
    from motioncraft.generation.streaming import MotionStream, stream_steps
    from motioncraft.plugins.registry import Registry

    registry = Registry.discover() if registry is None else registry
    pipe = motioncraft.load(args.model, branches=args.branch, device=args.device, registry=registry)
    args.steps = stream_steps(pipe, args.sampler, args.steps)
    stream = MotionStream(
        pipe,
        sample_rate=sample_rate,
        modality=args.modality,
        text=args.text,
        seed=args.seed,
        steps=args.steps,
        sampler=args.sampler,
        window=args.window,
        hop=args.hop,
        lookahead=args.lookahead,
        first=args.first,
        precision=args.precision,
    )
    stream.warm_up()  # before the first chunk is read: a live source's audio does not queue behind it
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    count, received = 0, 0
    for samples, arrived in chunks:
        received += len(samples)
        for motion in stream.push(samples):
            _emit(motion, out, count, received / sample_rate, arrived, args.npz_convention)
            count += 1
    for motion in stream.finish():
        _emit(motion, out, count, received / sample_rate, time.perf_counter(), args.npz_convention)
        count += 1
    _print(
        {"done": True, "chunks": count, "frames": stream.frames_out, "audio_seconds": round(received / sample_rate, 3)}
    )
    return 0


def _chunks(args: argparse.Namespace) -> tuple[Iterator[tuple[Any, float]], int]:
    """``((samples, arrival time), ...)`` and the sample rate; the arrival is when the chunk's last sample came."""
    if args.input == "-":
        rate = DEFAULT_PCM_RATE if args.sample_rate is None else args.sample_rate
        return _pcm_chunks(sys.stdin.buffer, rate, args.chunk_seconds), rate
    from motioncraft.audio import audio_info, iter_audio

    path = Path(args.input)
    rate = audio_info(path).sample_rate
    if args.sample_rate is not None and args.sample_rate != rate:
        raise ConfigError(f"--sample-rate {args.sample_rate} was given but the file is {rate} Hz", path=path)
    blocks = iter_audio(path, target_sr=rate, max_seconds=None, block_seconds=args.chunk_seconds)
    return _paced(blocks, rate, args.realtime), rate


def _pcm_chunks(source: BinaryIO, rate: int, seconds: float) -> Iterator[tuple[Any, float]]:
    import numpy as np

    size = max(2, 2 * round(seconds * rate))
    carry = b""
    while True:
        data = source.read(size - len(carry))
        if not data:
            break
        data, carry = carry + data, b""
        if len(data) % 2:
            data, carry = data[:-1], data[-1:]
        if data:
            yield np.frombuffer(data, dtype="<i2").copy(), time.perf_counter()
    if carry:
        raise InputFileError("ends in the middle of a 16-bit sample (an odd number of bytes)", path="<stdin>")


def _paced(blocks: Iterator[Any], rate: int, realtime: bool) -> Iterator[tuple[Any, float]]:
    began, received = time.perf_counter(), 0
    for block in blocks:
        received += len(block)
        if realtime:  # the chunk's end "arrives" once its duration has passed since the start
            time.sleep(max(0.0, began + received / rate - time.perf_counter()))
        yield block, time.perf_counter()


def _emit(motion: Any, out: Path, index: int, audio_seconds: float, arrived: float, convention: str) -> None:
    name = f"chunk-{index:06d}.npz"
    motion.save(out / name, convention=convention)
    _print(
        {
            "chunk": index,
            "file": name,
            "start_frame": int(motion.meta["stream_start"]),
            "frames": motion.num_frames,
            "audio_seconds": round(audio_seconds, 3),
            "compute_seconds": round(float(motion.meta["compute_seconds"]), 4),
            "latency_seconds": round(time.perf_counter() - arrived, 4),
        }
    )


def _print(record: dict[str, Any]) -> None:
    print(json.dumps(record), flush=True)
