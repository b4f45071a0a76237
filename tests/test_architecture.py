"""The import rule of ARCHITECTURE.md: imports point down the road, never back.

Reference: the ``layers`` block of ARCHITECTURE.md (read here as text) and the imports of
every module of ``epiopt/`` (read with :mod:`ast`, module-level and inside functions
alike, without importing anything). A module may import only modules of a lower layer;
inside a subpackage siblings may import one another, without a circle.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "epiopt"


def layers() -> dict[str, int]:
    """``{module or package name (without "epiopt."): layer}`` from ARCHITECTURE.md."""
    text = (ROOT / "ARCHITECTURE.md").read_text(encoding="utf-8")
    block = re.search(r"```layers\n(.*?)```", text, re.S)
    assert block, "ARCHITECTURE.md has no ```layers block"
    out = {}
    for line in block.group(1).splitlines():
        number, *names = line.split()
        for name in names:
            assert name not in out, f"{name} is given two layers"
            out[name] = int(number)
    return out


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports() -> dict[str, set[str]]:
    """``{module: modules of epiopt it imports}``, names without "epiopt." ("" the root)."""
    modules = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        found = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            targets = []
            if isinstance(node, ast.ImportFrom) and node.level:
                base = package.split(".") if package else []
                base = base[:len(base) - node.level + 1]
                stem = ".".join(base + ([node.module] if node.module else []))
                targets = [stem] if node.module else [
                    f"{stem}.{a.name}".lstrip(".") for a in node.names]
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("epiopt"):
                targets = [node.module.removeprefix("epiopt").lstrip(".")]
            elif isinstance(node, ast.Import):
                targets = [a.name.removeprefix("epiopt").lstrip(".") for a in node.names
                           if a.name == "epiopt" or a.name.startswith("epiopt.")]
            for t in targets:
                while t and t not in modules:  # a name imported from a module
                    t = t.rpartition(".")[0]
                if t != name:
                    found.add(t)
        graph[name] = found
    return graph


def layer_of(name: str, table: dict[str, int]) -> int | None:
    while name:
        if name in table:
            return table[name]
        name = name.rpartition(".")[0]
    return None


def violations(graph: dict[str, set[str]], table: dict[str, int]) -> list[str]:
    """Every import that breaks the rule, as a readable line."""
    out = []
    for a, targets in sorted(graph.items()):
        if a == "":
            continue  # the package root: checked on its own
        la = layer_of(a, table)
        if la is None:
            out.append(f"{a} has no layer in ARCHITECTURE.md")
            continue
        for b in sorted(targets):
            siblings = a.split(".")[0] == b.split(".")[0]  # inside one subpackage
            lb = 0 if b == "" else layer_of(b, table)
            if b == "" or siblings:
                continue
            if lb is None or lb >= la:
                out.append(f"{a} (layer {la}) imports {b} (layer {lb})")
    return out


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Import circles (depth-first search), each as the list of its modules."""
    found, state, stack = [], {}, []

    def visit(n):
        state[n] = "open"
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == "open":
                found.append(stack[stack.index(m):] + [m])
            elif m not in state:
                visit(m)
        stack.pop()
        state[n] = "done"

    for n in sorted(graph):
        if n not in state:
            visit(n)
    return found


def test_every_import_of_the_package_points_down_the_layers():
    assert violations(imports(), layers()) == []


def test_there_is_no_import_circle():
    assert cycles(imports()) == []


def test_the_package_root_re_exports_only_the_lowest_layers():
    table = layers()
    assert all(layer_of(b, table) <= 1 for b in imports()[""])


def test_every_layer_entry_is_a_module_of_the_package():
    modules = set(imports())
    assert [n for n in layers() if n not in modules] == []


def test_the_checks_can_fail():
    table = {"geometry": 1, "scene": 3, "estimation": 8}
    upward = {"geometry": {"scene"}, "scene": {"geometry"}, "estimation.nlp": set(),
              "estimation.grid": {"estimation.nlp"}, "imaging": set()}
    assert violations(upward, table) == ["geometry (layer 1) imports scene (layer 3)",
                                         "imaging has no layer in ARCHITECTURE.md"]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == [["a", "b", "c", "a"]]


@pytest.mark.parametrize("name", ["pipeline", "plotting.lines", "estimation.nlp"])
def test_the_reader_sees_lazy_and_relative_imports(name):
    graph = imports()
    expected = {"pipeline": {"contours", "errors", "geometry", "imaging", "rendering", "scene"},
                "plotting.lines": set(),
                "estimation.nlp": {"contours", "tangents"}}[name]
    assert graph[name] == expected
    assert "plotting.servo" in graph["commands.simulate"]  # imported inside a function
