"""The ``motioncraft`` command line: a lazy dispatcher (:mod:`motioncraft.cli.main`) over subcommand modules.

Each subcommand module exposes ``main(argv: list[str]) -> int`` and builds its own argparse parser;
:func:`motioncraft.cli.errors.run_guarded` applies the common error policy.
"""
