"""Dataset build and loader throughput.

    python benchmarks/bench_data.py [--sequences 200] [--frames 300] [--workers 2] [--batch-size 32]

Build: minutes of motion written per second of build time (shards + consolidation + statistics), with a
smooth random-walk motion generator and 2-dim speech features at 30 Hz written inline (``--synth`` builds the
library's synthetic dataset instead, when it is installed). Loader: windows per second through a DataLoader
with ``--workers`` workers for T2M crops and 64-frame speech windows.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np


def build_inline(out: Path, num_sequences: int, frames: int, seed: int) -> float:
    """Write ``num_sequences`` random-walk sequences; returns the minutes of motion written."""
    from motioncraft.data.store import DatasetWriter

    rng = np.random.default_rng(seed)
    present = np.ones(322, dtype=bool)
    present[209:309] = False  # no face shape, as in most sources
    total = 0
    with DatasetWriter(
        out,
        name="bench",
        licence="CC0-1.0",
        params={"n": num_sequences, "frames": frames},
        modalities={"speech": 30.0},
        overwrite=True,
    ) as w:
        for i in range(num_sequences):
            n = int(rng.integers(frames // 2, frames * 3 // 2))
            motion = np.cumsum(rng.normal(scale=0.01, size=(n, 322)), axis=0).astype(np.float32)
            speech = rng.random((n, 2), dtype=np.float32)
            split = ("train", "train", "train", "val", "test")[i % 5]
            w.add(f"b{i:05d}", motion, present, split, [f"a person does thing {i}"], features={"speech": speech})
            total += n
    return total / 30.0 / 60.0


def build_synth(out: Path, seed: int) -> float:
    from motioncraft.data.store import MotionStore
    from motioncraft.data.synth import build_synth as synth

    synth(out, seed=seed, overwrite=True, progress=False)
    return MotionStore.open(out).summary()["counts"]["total"]["minutes"]


def loader_rate(dataset, batch_size: int, workers: int, min_windows: int) -> float:
    from torch.utils.data import DataLoader

    from motioncraft.data.windows import collate

    loader = DataLoader(
        dataset,
        batch_size=batch_size,
        shuffle=True,
        num_workers=workers,
        collate_fn=collate,
        persistent_workers=workers > 0,
    )
    next(iter(loader))  # worker start-up is not throughput
    count, start = 0, time.perf_counter()
    while count < min_windows:
        for batch in loader:
            count += batch["motion"].shape[0]
    return count / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sequences", type=int, default=200)
    parser.add_argument("--frames", type=int, default=300, help="mean sequence length")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--batch-size", type=int, default=32)
    parser.add_argument("--windows", type=int, default=3000, help="windows to load per loader measurement")
    parser.add_argument("--synth", action="store_true", help="benchmark the library's synth builder")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    from motioncraft.data.store import MotionStore
    from motioncraft.data.windows import FixedWindows, TextMotionWindows  # imported before timing the build

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench"
        start = time.perf_counter()
        minutes = (
            build_synth(out, args.seed) if args.synth else build_inline(out, args.sequences, args.frames, args.seed)
        )
        seconds = time.perf_counter() - start
        size_mb = sum(f.stat().st_size for f in out.rglob("*") if f.is_file()) / 1e6
        print(
            f"build: {minutes:.1f} min of motion in {seconds:.2f} s = {minutes / seconds:.1f} min of motion/s "
            f"({size_mb:.1f} MB on disk)"
        )

        store = MotionStore.open(out)
        t2m = TextMotionWindows(store, "train")
        rate = loader_rate(t2m, args.batch_size, args.workers, args.windows)
        print(
            f"loader t2m crops: {rate:.0f} windows/s "
            f"({args.workers} workers, batch {args.batch_size}, {len(t2m)} items)"
        )
        if "speech" in store.modalities:
            speech = FixedWindows(store, "train", "speech", window=64, stride=64)
            rate = loader_rate(speech, args.batch_size, args.workers, args.windows)
            print(f"loader speech 64/64: {rate:.0f} windows/s ({args.workers} workers, {len(speech)} windows)")


if __name__ == "__main__":
    main()
