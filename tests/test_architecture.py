"""Imports point down the layers of STYLE.md: no cycles, nothing imports the CLI."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "motionstyle"
LAYERS = {
    0: ["errors"],
    1: ["skeleton", "motion"],
    2: ["rotations", "groups", "stats", "io", "io.files", "io.bvh", "fk", "progress"],
    3: ["spaces", "maps"],
    4: ["model", "evaluate"],
    5: ["transfer"],
    6: ["pipeline", "stream", "demo", "render", "render.scene", "render.preview", "render.plot", "render.viewer"],
    7: ["batch"],
    8: ["cli", "__main__", "__init__"],
}
LEVEL = {name: level for level, names in LAYERS.items() for name in names}


def module_name(path: Path) -> str:
    rel = path.relative_to(SRC).with_suffix("")
    parts = [p for p in rel.parts if p != "__init__"] or ["__init__"]
    return ".".join(parts)


def imports(path: Path) -> set[str]:
    name = module_name(path)
    package = name.split(".")[:-1] if path.name != "__init__.py" else name.split(".")
    package = [] if name == "__init__" else package
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package[: len(package) - node.level + 1]
            target = ".".join(base + ([node.module] if node.module else []))
            candidates = [target] + [f"{target}.{a.name}" for a in node.names]
            found.update(c for c in candidates if c in LEVEL)
    return found - {name}


MODULES = sorted(SRC.rglob("*.py"))


@pytest.mark.parametrize("path", MODULES, ids=lambda p: module_name(p))
def test_imports_point_down(path):
    name = module_name(path)
    assert name in LEVEL, f"{name} has no layer in tests/test_architecture.py"
    for target in imports(path):
        assert LEVEL[target] <= LEVEL[name], f"{name} (layer {LEVEL[name]}) imports {target} (layer {LEVEL[target]})"
        assert target != "cli" or name == "__main__"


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
