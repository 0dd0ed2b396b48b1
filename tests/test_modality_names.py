"""The core is modality-generic: outside a short allowlist no module of ``src/motioncraft`` names the speech or
music modality or their tasks (CONTRIBUTING.md, "Writing a modality plugin": the core needs no change).

What a modality needs (windows, metrics, beats) comes from its plugin's spec, so the check looks at the code
itself: string literals and identifiers (names, attributes, arguments, keywords, definitions, imports) containing
``speech``, ``music``, ``s2g`` or ``m2d``, case-insensitively. Docstrings and comments are documentation and may.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

import motioncraft

SOURCE = Path(motioncraft.__file__).resolve().parent
NAMES = re.compile(r"speech|music|s2g|m2d", re.IGNORECASE)

#: module (relative to src/motioncraft; a folder covers its modules) -> why it may name them
ALLOWED: dict[str, str] = {
    "cli/generate.py": "the --speech/--music shorthands of --cond speech=FILE / music=FILE",
    "generation/pipeline.py": "the speech=/music= shorthands of generate(**conditions)",
    "cli/quickstart.py": "the quick start trains and demonstrates the two shipped plugins' recipes",
    "plugins/registry.py": "KNOWN_MODALITIES, the install hint table of the official plugins",
    "data/converters/beat2.py": "BEAT2 is a speech dataset: it writes the speech feature track",
    "data/converters/finedance.py": "FineDance is a music dataset: it writes the music feature track",
    "data/synth": "the synthetic benchmark generates speech and music sequences and their feature tracks",
    "testing/source_layouts.py": "writes FineDance's own source layout (its music_wav folder) for converter tests",
}


def _docstrings(tree: ast.AST) -> set[int]:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                out.add(id(first.value))
    return out


def modality_names(source: str) -> list[tuple[int, str]]:
    """``(line, text)`` of every string literal (not a docstring) and identifier of ``source`` naming them."""
    tree = ast.parse(source)
    docstrings = _docstrings(tree)
    hits = []
    for node in ast.walk(tree):
        texts: list[str] = []
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings:
            texts = [node.value]
        elif isinstance(node, ast.Name):
            texts = [node.id]
        elif isinstance(node, ast.Attribute):
            texts = [node.attr]
        elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            texts = [node.name]
        elif isinstance(node, ast.arg | ast.keyword) and node.arg:
            texts = [node.arg]
        elif isinstance(node, ast.alias):
            texts = [node.name, node.asname or ""]
        elif isinstance(node, ast.ImportFrom) and node.module:
            texts = [node.module]
        hits += [(getattr(node, "lineno", 0), t) for t in texts if NAMES.search(t)]
    return sorted(hits)


def _allowed(relative: str) -> bool:
    return any(relative == key or relative.startswith(f"{key}/") for key in ALLOWED)


def test_the_core_never_names_the_shipped_modalities_outside_the_allowlist():
    offenders = {}
    for path in sorted(SOURCE.rglob("*.py")):
        relative = path.relative_to(SOURCE).as_posix()
        if not _allowed(relative):
            hits = modality_names(path.read_text(encoding="utf-8"))
            if hits:
                offenders[relative] = hits[:3]
    assert not offenders, "the core must take what a modality needs from its plugin spec, not name it: " + "; ".join(
        f"{p} line {hits[0][0]} ({hits[0][1][:40]!r})" for p, hits in offenders.items()
    )


@pytest.mark.parametrize("entry", sorted(ALLOWED))
def test_every_allowlist_entry_is_still_needed(entry):
    target = SOURCE / entry
    files = sorted(target.rglob("*.py")) if target.is_dir() else [target]
    assert files, f"{entry} does not exist: remove it from ALLOWED"
    assert any(modality_names(f.read_text(encoding="utf-8")) for f in files), (
        f"{entry} no longer names a shipped modality: remove it from ALLOWED"
    )


def test_the_check_sees_literals_and_identifiers_but_not_docs():
    code = '''
"""Module docs may say speech."""
from motioncraft_music.features import BEAT as beat  # a comment may say music
SPEECH_ONSET_CHANNEL = 1

def score(task="s2g", *, m2d_window=120):
    """Function docs may say music."""
    return cond["music"], settings.speech_beats
'''
    assert [t for _, t in modality_names(code)] == [
        "motioncraft_music.features",
        "SPEECH_ONSET_CHANNEL",
        "m2d_window",
        "s2g",
        "music",
        "speech_beats",
    ]
