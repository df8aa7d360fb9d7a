"""Dependencies point one way (planning and control never import the layers above them), and
their files and functions stay a size a reader can hold."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import mecanav

PACKAGE = Path(mecanav.__file__).parent
ABOVE = {
    "planning": (
        "mecanav.scenario",
        "mecanav.sim",
        "mecanav.runner",
        "mecanav.cli",
        "mecanav.bench",
    ),
    "control": ("mecanav.planning", "mecanav.scenario", "mecanav.sim", "mecanav.perception"),
}


def _imports(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.append(node.module)
    return names


@pytest.mark.parametrize("layer", sorted(ABOVE))
def test_no_import_from_a_layer_above(layer: str) -> None:
    bad = [
        f"{path.relative_to(PACKAGE)} imports {name}"
        for path in sorted((PACKAGE / layer).rglob("*.py"))
        for name in _imports(path)
        if name.startswith(ABOVE[layer])
    ]
    assert bad == []


def test_source_files_stay_small() -> None:
    """No module of planning or control over ~600 lines."""
    long = [
        f"{path.relative_to(PACKAGE)}: {n} lines"
        for layer in ABOVE
        for path in sorted((PACKAGE / layer).rglob("*.py"))
        if (n := len(path.read_text(encoding="utf-8").splitlines())) > 600
    ]
    assert long == []


def test_functions_stay_short() -> None:
    """No function of planning or control over ~80 lines."""
    long = []
    for layer in ABOVE:
        for path in sorted((PACKAGE / layer).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                    n = node.end_lineno - node.lineno + 1
                    if n > 80:
                        long.append(f"{path.relative_to(PACKAGE)}:{node.name}: {n} lines")
    assert long == []
