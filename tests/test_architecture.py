"""Imports point down the layers of docs/architecture.md: no cycles, nothing imports the CLI."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "motionstyle"


def read_layers() -> dict[int, list[str]]:
    """The layer table of docs/architecture.md: ``| 0 | errors | ... |`` rows."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    rows = re.findall(r"^\| (\d+) \| ([^|]+) \|", text, re.M)
    return {int(level): [m.strip().replace("\\_", "_") for m in modules.split(",")] for level, modules in rows}


LAYERS = read_layers()
LEVEL = {name: level for level, names in LAYERS.items() for name in names}


def module_name(path: Path) -> str:
    rel = path.relative_to(SRC).with_suffix("")
    parts = [p for p in rel.parts if p != "__init__"] or ["__init__"]
    return ".".join(parts)


def imports(path: Path) -> set[str]:
    """Our modules that ``path`` imports."""
    return imports_of(path.read_text(), module_name(path), path.name == "__init__.py")


def imports_of(source: str, name: str, is_package: bool) -> set[str]:
    """Our modules that the module ``name`` imports, relative (``from .x``) or absolute
    (``import motionstyle.x``, ``from motionstyle.x import y``)."""
    package = name.split(".") if is_package else name.split(".")[:-1]
    package = [] if name == "__init__" else package
    found = set()
    for node in ast.walk(ast.parse(source)):
        targets: list[str] = []
        if isinstance(node, ast.ImportFrom) and node.level:
            base = ".".join(package[: len(package) - node.level + 1] + ([node.module] if node.module else []))
            targets = [base] + [f"{base}.{a.name}".lstrip(".") for a in node.names]
        elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "motionstyle":
            base = node.module.removeprefix("motionstyle").lstrip(".")  # type: ignore[union-attr]
            targets = [base or "__init__"] + [f"{base}.{a.name}".lstrip(".") for a in node.names]
        elif isinstance(node, ast.Import):
            targets = [a.name.removeprefix("motionstyle").lstrip(".") or "__init__"
                       for a in node.names if a.name.split(".")[0] == "motionstyle"]
        found.update(t.lstrip(".") for t in targets if t.lstrip(".") in LEVEL)
    return found - {name}


MODULES = sorted(SRC.rglob("*.py"))


def test_the_layer_table_is_read():
    assert LAYERS[0] == ["errors", "options", "stdio", "signals"] and "transfer" in LEVEL and "__init__" in LEVEL


@pytest.mark.parametrize("path", MODULES, ids=lambda p: module_name(p))
def test_imports_point_down(path):
    name = module_name(path)
    assert name in LEVEL, f"{name} has no layer in docs/architecture.md"
    for target in imports(path):
        assert LEVEL[target] <= LEVEL[name], f"{name} (layer {LEVEL[name]}) imports {target} (layer {LEVEL[target]})"
        assert target != "cli" or name == "__main__"


def test_absolute_and_relative_imports_are_both_found():
    source = "import motionstyle.transfer\nfrom motionstyle.cli import main\nfrom ..spaces import make_space\n"
    assert imports_of(source, "render.plot", False) == {"transfer", "cli", "spaces"}
    assert imports_of("from . import bvh\n", "io", True) == {"io.bvh"}


def test_no_import_cycles():
    graph = {module_name(p): imports(p) for p in MODULES}
    state: dict[str, int] = {}

    def visit(node, trail):
        if state.get(node) == 1:
            raise AssertionError(" -> ".join(trail + [node]))
        if state.get(node) == 2:
            return
        state[node] = 1
        for nxt in graph.get(node, ()):
            if nxt != "__init__" and not nxt.startswith(node + "."):
                visit(nxt, trail + [node])
        state[node] = 2

    for node in graph:
        if node != "__init__":
            visit(node, [])
