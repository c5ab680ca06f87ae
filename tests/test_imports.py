"""The layers of granflow import downward only: no import circle between its modules.

Every import statement is counted, also those inside functions (a lazy import
hides a circle at start-up but keeps the two modules tied to each other).
"""

from __future__ import annotations

import ast
from pathlib import Path

import granflow

ROOT = Path(granflow.__file__).resolve().parent


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in ROOT.rglob("*.py")}


def _resolve(module: str, is_package: bool, level: int, name: str | None) -> str:
    """Absolute name of ``from <level dots><name> import ...`` written in ``module``."""
    base = module.split(".")
    if not is_package:
        base = base[:-1]
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def import_graph() -> dict[str, set[str]]:
    """Module -> the granflow modules it imports (a submodule where one is named)."""
    mods = _modules()
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for mod, path in mods.items():
        is_package = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = (_resolve(mod, is_package, node.level, node.module) if node.level
                        else node.module or "")
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base
                           for a in node.names]
            for t in targets:
                if t in mods and t != mod:
                    graph[mod].add(t)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_graph_sees_known_imports():
    g = import_graph()
    assert "granflow.physics.coefficients" in g["granflow.physics.material"]
    assert "granflow.physics.closures" in g["granflow.physics.boundary"]
    assert "granflow.scenes.base" in g["granflow.solvers.bvp.solve"]


def test_no_import_circle_inside_granflow():
    assert _cycles(import_graph()) == []


def test_the_circle_finder_finds_a_circle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


#: The layers, lowest first: a module may import its own layer and those below it only.
LAYERS = ["granflow.physics", "granflow.scenes", "granflow.solvers", "granflow.studies",
          "granflow.cli"]


def _layer(module: str) -> int | None:
    for i, prefix in enumerate(LAYERS):
        if module == prefix or module.startswith(prefix + "."):
            return i
    return None


def test_every_import_goes_downward():
    upward = sorted((mod, t) for mod, targets in import_graph().items() for t in targets
                    if _layer(mod) is not None and _layer(t) is not None
                    and _layer(t) > _layer(mod))
    assert upward == []


def test_the_layer_check_sees_an_upward_import():
    assert _layer("granflow.studies.branches.branch") > _layer("granflow.solvers.sharp.stability")
