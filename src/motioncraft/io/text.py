"""Reading small text inputs (timelines, constraint and path files, prompt lists) with one-line errors."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from motioncraft.errors import InputFileError


def read_text_file(path: str | Path, what: str) -> str:
    """The UTF-8 text of ``path``; a missing or unreadable file is an :class:`InputFileError` naming ``what``."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputFileError(f"{what} not found", path=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(f"cannot read {what} ({exc})", path=path) from None


def parse_json_or_yaml(text: str, path: str | Path, problem: str) -> Any:
    """``text`` parsed as JSON (a ``.json`` file) or safe YAML; a syntax error is ``problem (first line)``."""
    import yaml

    path = Path(path)
    try:
        return json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        raise InputFileError(f"{problem} ({str(exc).splitlines()[0]})", path=path) from None
