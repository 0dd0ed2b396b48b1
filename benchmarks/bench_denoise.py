"""How much of the noise's frame-to-frame change does the network leave in its x̂₀ at the last sampling steps?

    python benchmarks/bench_denoise.py --model OUT/runs/t2m/model [--branch OUT/runs/s2g-synth/branch \\
        --speech clip.flac] [--text "a person is giving a speech"] [--seconds 10.6] [--steps 50] [--seed 0]

Generates one motion with DDIM (``--steps``) and records ``x_t`` and the guided ``x̂₀`` at the last steps (index
``k`` is training timestep ``k · 1000 / steps``; index 0 is t = 0). It prints their mean absolute frame-to-frame
change in the model's normalised units for the root height, the root's ground-plane step and the body pose. One
height unit is the dataset's height std (printed), so a figure times it is centimetres of bob per frame. A
still speaker should have almost none; what the x̂₀ keeps there is noise the network did not remove
(benchmarks/RESULTS.md, "Where the speaker's bob comes from").
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import torch

from motioncraft.diffusion.ddim import DDIMSampler
from motioncraft.motion.layout import SLICES

INDICES = (20, 10, 5, 3, 2, 1, 0)
TRANS = SLICES["trans"].start
GROUPS = {
    "height": [TRANS + 1],
    "ground step": [TRANS, TRANS + 2],
    "body pose": list(range(SLICES["pose_body"].start, SLICES["pose_body"].stop)),
}


@contextmanager
def recording(store: dict[tuple[str, int], list[torch.Tensor]]) -> Iterator[None]:
    """Record ``x_t`` and ``x̂₀`` of every :meth:`DDIMSampler.step` at :data:`INDICES` while the block runs."""
    original = DDIMSampler.step

    def step(self, x_t, x0, index, generator):  # type: ignore[no-untyped-def]
        if index in INDICES:
            store.setdefault(("x_t", index), []).append(x_t.detach().reshape(-1, *x_t.shape[-2:]).clone())
            store.setdefault(("x0", index), []).append(x0.detach().reshape(-1, *x0.shape[-2:]).clone())
        return original(self, x_t, x0, index, generator)

    DDIMSampler.step = step  # type: ignore[method-assign]
    try:
        yield
    finally:
        DDIMSampler.step = original  # type: ignore[method-assign]


def frame_change(x: torch.Tensor, channels: list[int]) -> float:
    """Mean absolute change from one frame to the next of ``channels`` of ``x`` (N, frames, values)."""
    return float((x[:, 1:, channels] - x[:, :-1, channels]).abs().mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", type=Path, required=True, help="stage-1 model folder")
    parser.add_argument("--branch", type=Path, action="append", default=[], help="control branch folder")
    parser.add_argument("--speech", type=Path, help="speech recording (with a speech branch)")
    parser.add_argument("--music", type=Path, help="music recording (with a music branch)")
    parser.add_argument("--text", default="a person is giving a speech")
    parser.add_argument("--seconds", type=float, default=None, help="length (default: the audio's, else 6 s)")
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    import motioncraft

    pipe = motioncraft.load(args.model, branches=args.branch, device="cpu")
    store: dict[tuple[str, int], list[torch.Tensor]] = {}
    seconds = args.seconds if args.seconds or args.speech or args.music else 6.0
    with recording(store):
        motion = pipe.generate(
            args.text,
            speech=args.speech,
            music=args.music,
            seconds=seconds,
            seed=args.seed,
            steps=args.steps,
            sampler="ddim",
        )
    trans = torch.as_tensor(motion.trans, dtype=torch.float64)
    step = trans[1:] - trans[:-1]
    height_std = float(pipe.model.std[TRANS + 1])
    print(f"# x_t and x̂₀ at the last DDIM-{args.steps} steps: `{args.model}`, {args.text!r}, seed {args.seed}")
    print(
        f"output: root step {100 * float(step.norm(dim=-1).mean()):.3f} cm/frame, bob {100 * float(step[:, 1].abs().mean()):.3f}, "
        f"ground-plane step {100 * float(step[:, [0, 2]].norm(dim=-1).mean()):.3f}; one height unit = {100 * height_std:.1f} cm"
    )
    print()
    present = [i for i in INDICES if ("x0", i) in store]
    print(
        "| mean frame-to-frame change (normalised) | "
        + " | ".join(f"{i} (t={i * 1000 // args.steps})" for i in present)
        + " |"
    )
    print("|:--|" + "--:|" * len(present))
    for name, channels in GROUPS.items():
        for kind in ("x_t", "x0"):
            label = f"{'x_t' if kind == 'x_t' else 'x̂₀'} {name}"
            values = [frame_change(torch.cat(store[(kind, i)]), channels) for i in present]
            print(f"| {label} | " + " | ".join(f"{v:.4f}" for v in values) + " |")


if __name__ == "__main__":
    main()
