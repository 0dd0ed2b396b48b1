"""The dataset adapter of the trajectory modality, and the path track every dataset gets from its own motion.

:class:`TrajectoryWindows` is the core's :class:`~motioncraft.data.windows.ModalityWindows` with this modality:
every ``WINDOW``-frame window every ``STRIDE`` frames, with its aligned ``cond["trajectory"]`` path. The spec's
``dataset_ref`` names it: ``MotionDataModule(modality="trajectory")`` and ``motioncraft eval --modality
trajectory`` cut their windows with it.

The path needs no recording of its own: it is the root path of the motion itself (:func:`motion_path`).
``python -m motioncraft_trajectory.dataset SRC OUT`` copies a built dataset (e.g. from ``motioncraft data build
synth``, or any converted one) and adds that track to every sequence, so that the core's loaders, statistics and
``eval`` find it like any other modality's features.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from motioncraft.data.store import DatasetWriter, MotionStore
from motioncraft.data.windows import ModalityWindows
from motioncraft_trajectory.path import motion_path
from motioncraft_trajectory.spec import FEATURE_RATE, NAME, STRIDE, WINDOW


class TrajectoryWindows(ModalityWindows):
    """Every ``window``-frame window every ``stride`` frames of a store's ``split``, with its path."""

    modality = NAME
    default_window = WINDOW
    default_stride = STRIDE


def build_path_dataset(source: str | Path, out_dir: str | Path, *, overwrite: bool = False) -> Path:
    """Copy the dataset ``source`` to ``out_dir`` with every sequence's own root path as its trajectory track."""
    store = MotionStore.open(source)
    rates = {m: info.rate for m, info in store.modalities.items()}
    with DatasetWriter(
        out_dir,
        name=f"{store.name}-{NAME}",
        licence=store.manifest.get("licences") or ["unknown"],
        sources=[store.path],
        overwrite=overwrite,
        modalities={**rates, NAME: FEATURE_RATE},
        description=f"{store.name} with each sequence's root path as the {NAME} condition",
    ) as writer:
        for seq in store:
            if writer.has(seq.id):  # resuming an interrupted build
                continue
            motion = np.asarray(store.motion(seq))
            features = {m: store.features(seq, m) for m in seq.features}
            features[NAME] = motion_path(motion)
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
        description=build_path_dataset.__doc__,
    )
    parser.add_argument("source", type=Path, help="a built MotionCraft dataset folder (e.g. data/synth)")
    parser.add_argument("out", type=Path, help="dataset folder to create")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing dataset at OUT")
    args = parser.parse_args(argv)
    print(build_path_dataset(args.source, args.out, overwrite=args.overwrite))
    return 0


if __name__ == "__main__":
    from motioncraft.cli.errors import run_guarded

    sys.exit(run_guarded(main, sys.argv[1:]))
