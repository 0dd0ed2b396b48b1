"""The layer contract of ARCHITECTURE.md (import-linter, configured in pyproject.toml) and the lazy exports.

A package may import only from the layers below its own, and no two top-level packages import each other;
each package's lazy-export table (``motioncraft._lazy``) names exactly what its ``if TYPE_CHECKING:`` block
imports, so type checkers and readers see the same names the package hands out at run time.
"""

from __future__ import annotations

import ast
import importlib
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = [ROOT / "src", *sorted((ROOT / "plugins").glob("motioncraft-*/src"))]


def _lint_imports() -> str:
    found = shutil.which("lint-imports", path=str(Path(sys.executable).parent)) or shutil.which("lint-imports")
    if found is None:
        pytest.skip("import-linter is not installed (it is in the dev extra)")
    return found


def test_the_layer_contract_holds() -> None:
    # this checkout's sources first, so that the contract is checked on the code these tests import
    path = os.pathsep.join([*map(str, SOURCES), os.environ.get("PYTHONPATH", "")])
    result = subprocess.run(
        [_lint_imports(), "--no-cache", "--no-logo", str(ROOT / "pyproject.toml")],
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": path},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, f"the import-layer contract is broken:\n{result.stdout}{result.stderr}"
    assert "0 broken" in result.stdout


def _lazy_modules() -> list[Path]:
    return sorted(
        p
        for src in SOURCES
        for p in src.rglob("*.py")
        if p.name != "_lazy.py" and "lazy_exports(" in p.read_text(encoding="utf-8")
    )


def _module_name(path: Path) -> str:
    src = next(s for s in SOURCES if s in path.parents)
    parts = path.relative_to(src).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _lazy_table(tree: ast.Module, name: str) -> dict[str, str]:
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == name for t in node.targets):
            return ast.literal_eval(node.value)
    return {}


def _type_checking_imports(tree: ast.Module) -> dict[str, str]:
    names: dict[str, str] = {}
    for node in tree.body:
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            for stmt in node.body:
                assert isinstance(stmt, ast.ImportFrom), f"line {stmt.lineno}: only 'from m import name' belongs here"
                names.update({alias.asname or alias.name: stmt.module for alias in stmt.names})
    return names


LAZY_MODULES = _lazy_modules()


def test_lazy_modules_are_found() -> None:
    assert {"motioncraft", "motioncraft.training", "motioncraft.data"} <= {_module_name(p) for p in LAZY_MODULES}


@pytest.mark.parametrize("path", LAZY_MODULES, ids=_module_name)
def test_lazy_exports_match_their_type_checking_imports(path: Path) -> None:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    lazy = _lazy_table(tree, "_LAZY")
    assert lazy, f"{path}: calls lazy_exports without a literal _LAZY table"
    assert lazy == _type_checking_imports(tree), f"{path}: _LAZY and the TYPE_CHECKING imports differ"

    package = importlib.import_module(_module_name(path))
    for name, module in lazy.items():
        value = getattr(package, name)
        assert value is getattr(importlib.import_module(module), name), f"{package.__name__}.{name}"
        assert name in dir(package)
    for old, new in _lazy_table(tree, "_RENAMED").items():
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            assert getattr(package, old) is getattr(package, new)
        assert any(issubclass(w.category, DeprecationWarning) and new in str(w.message) for w in caught)
    with pytest.raises(AttributeError, match="no attribute"):
        package.not_an_export  # noqa: B018
