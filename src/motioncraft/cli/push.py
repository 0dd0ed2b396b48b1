"""``motioncraft push RUN_FOLDER --repo org/name``: share a trained model or branch on the Hugging Face Hub.

Uploads the weights and their config with a generated model card (architecture, training data and their
licences, the training run, provenance) and the run's training config. Log in first with ``hf auth login``
(or set ``HF_TOKEN``). Others then load it by name: ``motioncraft.load("org/name")`` or ``--model org/name``.
"""

from __future__ import annotations

import argparse
import sys
import typing
from pathlib import Path

from motioncraft.cli.errors import PROG, run_guarded
from motioncraft.cli.parsing import ConfigErrorParser as _Parser

NAME = f"{PROG} push"


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog=NAME,
        description=__doc__.split("\n\n")[0].split(": ", 1)[1],
        allow_abbrev=False,
        epilog="example: motioncraft push runs/t2m-tiny-synth --repo my-org/motioncraft-tiny-synth",
    )
    parser.add_argument(
        "folder",
        type=Path,
        metavar="RUN_FOLDER",
        help="a run folder (with model/ or branch/), or the model/ or branch/ folder itself",
    )
    parser.add_argument("--repo", required=True, metavar="ORG/NAME", help="Hub model repo (created if missing)")
    parser.add_argument("--revision", default=None, metavar="BRANCH", help="Hub branch to push to (default main)")
    parser.add_argument("--private", action="store_true", help="create the repo as private")
    parser.add_argument("--message", default=None, help="commit message")
    parser.add_argument("--dry-run", action="store_true", help="print the model card instead of uploading")
    return parser


def main(argv: list[str], api: typing.Any = None) -> int:
    """Run ``motioncraft push``; ``api`` replaces :class:`huggingface_hub.HfApi` (tests)."""
    args = build_parser().parse_args(argv)
    from motioncraft.checkpoints.hub import find_pushable, parse_hub_id, push_folder

    if args.dry_run:
        from motioncraft.checkpoints.branch import read_branch_config
        from motioncraft.checkpoints.bundle import read_bundle_config
        from motioncraft.checkpoints.model_card import card_facts, model_card

        source, kind, run = find_pushable(args.folder)
        source, config = (read_bundle_config if kind == "model" else read_branch_config)(source)
        weights = source / ("model.safetensors" if kind == "model" else "branch.safetensors")
        print(model_card(card_facts(source, kind, config, weights, run), parse_hub_id(args.repo).repo_id), end="")
        return 0
    url, commit = push_folder(
        args.folder, args.repo, private=args.private, revision=args.revision, commit_message=args.message, api=api
    )
    print(f"pushed to {url} ({commit})")
    return 0


if __name__ == "__main__":
    sys.exit(run_guarded(main, sys.argv[1:]))
