"""The argparse parser every ``motioncraft`` command builds, so that all of them speak one grammar.

- Help is plain text: descriptions are often a module docstring's first line, whose reStructuredText
  markup (double backticks, ``:func:`` roles) is removed from everything the parser prints
  (:func:`plain_text`), in this one place.
- Flags are kebab-case (``--ckpt-path``); the snake_case spelling of any long flag (``--ckpt_path``) is
  accepted as the same flag, without showing twice in ``--help``.
- :class:`ConfigErrorParser` turns usage errors into a one-line :class:`~motioncraft.errors.ConfigError`
  (exit code 2, no usage dump) for the commands that want that.
"""

from __future__ import annotations

import argparse
import re
import typing
from collections.abc import Sequence

from motioncraft.errors import ConfigError

__all__ = ["CommandParser", "ConfigErrorParser", "parse_pairs", "plain_text"]

# :role:`~pkg.mod.name` or :role:`name` (Sphinx cross-references)
_ROLE = re.compile(r":[a-z]+(?::[a-z]+)?:`(~?)([^`<]*?)(?:\s*<[^`>]*>)?`")
_DOUBLE_BACKTICKS = re.compile(r"``(.+?)``", re.DOTALL)


def plain_text(text: str) -> str:
    """``text`` without reStructuredText inline markup: ````code```` -> ``code``, ``:func:`~a.b``` -> ``b``."""

    def role(match: re.Match[str]) -> str:
        target = match.group(2).strip()
        return target.rsplit(".", 1)[-1] if match.group(1) else target

    text = _ROLE.sub(role, text)
    text = _DOUBLE_BACKTICKS.sub(r"\1", text)
    return text.replace("\\ ", "")  # reST's escaped space ("ConfigError\ s")


class CommandParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` with plain-text help and snake_case aliases of kebab-case flags.

    Subparsers made by :meth:`add_subparsers` are of the same class, so subcommands share both.
    """

    def format_usage(self) -> str:
        return plain_text(super().format_usage())

    def format_help(self) -> str:
        return plain_text(super().format_help())

    def parse_known_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> tuple[argparse.Namespace, list[str]]:
        if args is None:
            import sys

            args = sys.argv[1:]
        return super().parse_known_args(self._kebab_flags(list(args)), namespace)

    def _kebab_flags(self, args: list[str]) -> list[str]:
        """``--some_flag[=v]`` -> ``--some-flag[=v]`` where only the kebab-case spelling is an option here.

        Anything else is left alone (a value, an unknown option forwarded to Lightning such as
        ``--trainer.max_steps``, everything after ``--``).
        """
        known = self._option_string_actions
        out: list[str] = []
        for i, token in enumerate(args):
            if token == "--":
                return out + args[i:]
            name, eq, value = token.partition("=")
            if name.startswith("--") and "_" in name and name not in known:
                kebab = "--" + name[2:].replace("_", "-")
                if kebab in known:
                    token = kebab + eq + value
            out.append(token)
        return out


class ConfigErrorParser(CommandParser):
    """A :class:`CommandParser` whose usage errors are one-line :class:`~motioncraft.errors.ConfigError` s."""

    def error(self, message: str) -> typing.NoReturn:
        raise ConfigError(f"{self.prog}: {message} (see --help)")


def parse_pairs(value: str | None, what: str) -> dict[str, float]:
    """``"text=2.5,speech=2"`` → ``{"text": 2.5, "speech": 2.0}``."""
    if not value:
        return {}
    out = {}
    for item in value.split(","):
        key, sep, number = item.partition("=")
        try:
            if not sep:
                raise ValueError
            out[key.strip()] = float(number)
        except ValueError:
            raise ConfigError(f"{what} must look like name=number,name=number; got {value!r}") from None
    return out
