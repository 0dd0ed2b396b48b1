"""The dataset adapter of the trajectory modality, and a demo dataset.

:class:`TrajectoryWindows` is the core's :class:`~motioncraft.data.windows.ModalityWindows`
with this modality: every ``window``-frame window every ``stride`` frames (default: the spec's
``WINDOW``/``STRIDE``), with its aligned ``cond[NAME]`` features. The spec's ``dataset_ref`` names it:
``MotionDataModule(modality=NAME)`` and ``motioncraft eval --modality NAME`` cut their windows with it.

``python -m motioncraft_trajectory.dataset SRC OUT``
copies a built dataset (e.g. from ``motioncraft data build synth``) and adds a stand-in
signal of this modality to every sequence (:func:`demo_signal`, derived from the motion
itself), so the recipe ``trajectory-synth`` runs end to end before real data exists.
For real data write ``features={NAME: extract_features(...)}`` with
:class:`~motioncraft.data.store.DatasetWriter` instead.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from motioncraft.data.store import DatasetWriter, MotionStore
from motioncraft.data.windows import ModalityWindows
from motioncraft.motion.layout import FPS

from motioncraft_trajectory.features import extract_features
from motioncraft_trajectory.spec import FEATURE_DIM, FEATURE_RATE, NAME, STRIDE, WINDOW


class TrajectoryWindows(ModalityWindows):
    """Every ``window``-frame window every ``stride`` frames of a store's ``split``, with its features."""

    modality = NAME
    default_window = WINDOW
    default_stride = STRIDE


def demo_signal(motion: np.ndarray, seed: int = 0) -> np.ndarray:
    """A stand-in ``(F, FEATURE_DIM)`` signal at 30 fps: a fixed random projection of the motion's velocity."""
    dims = motion.shape[1]
    projection = np.random.default_rng(seed).standard_normal((dims, FEATURE_DIM)) / np.sqrt(dims)
    velocity = np.diff(np.asarray(motion, dtype=np.float64), axis=0, prepend=motion[:1]) * FPS
    return velocity @ projection


def build_demo_dataset(source: str | Path, out_dir: str | Path, *, overwrite: bool = False) -> Path:
    """Copy the dataset ``source`` to ``out_dir`` with a feature track of this modality in every sequence."""
    store = MotionStore.open(source)
    rates = {m: info.rate for m, info in store.modalities.items()}
    with DatasetWriter(
        out_dir,
        name=f"{store.name}-{NAME}",
        licence=store.manifest.get("licences") or ["unknown"],
        sources=[store.path],
        overwrite=overwrite,
        modalities={**rates, NAME: FEATURE_RATE},
        description=f"{store.name} with a stand-in {NAME} signal (demo_signal)",
    ) as writer:
        for seq in store:
            if writer.has(seq.id):  # resuming an interrupted build
                continue
            motion = np.asarray(store.motion(seq))
            features = {m: store.features(seq, m) for m in seq.features}
            features[NAME] = extract_features(demo_signal(motion), sample_rate=FPS)
            writer.add(
                seq.id,
                motion,
                store.present(seq),
                seq.split,
                list(seq.captions),
                features=features,
                audio=store.audio_path(seq),
                meta=dict(seq.meta),
            )
    return writer.path


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(
        prog=f"python -m {__spec__.name if __spec__ else __name__}",
        description=build_demo_dataset.__doc__,
    )
    parser.add_argument("source", type=Path, help="a built MotionCraft dataset folder (e.g. data/synth)")
    parser.add_argument("out", type=Path, help="dataset folder to create")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing dataset at OUT")
    args = parser.parse_args(argv)
    print(build_demo_dataset(args.source, args.out, overwrite=args.overwrite))
    return 0


if __name__ == "__main__":
    from motioncraft.cli.errors import run_guarded

    sys.exit(run_guarded(main, sys.argv[1:]))
