"""The package's layers: no module imports, directly or through others, a module that imports it back.

Every module is parsed (never imported); an edge ``a -> b`` is any import of ``b`` in ``a``:
module level, inside functions, under ``if TYPE_CHECKING``, and ``importlib.import_module``
with a constant name. ``from pkg import name`` points at ``pkg.name`` where that is a module,
else at ``pkg``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import codesign_jax

ROOT = Path(codesign_jax.__file__).parent
PACKAGE = "codesign_jax"


def modules(root: Path = ROOT, package: str = PACKAGE) -> dict[str, tuple[Path, bool]]:
    """{dotted name: (path, is a package)} of every module under ``root``."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = [package, *path.relative_to(root).with_suffix("").parts]
        is_pkg = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_pkg else parts)] = (path, is_pkg)
    return out


def import_graph(mods: dict[str, tuple[Path, bool]]) -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for name, (path, is_pkg) in mods.items():
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parent = name.split(".") if is_pkg else name.split(".")[:-1]
                    parent = parent[: len(parent) - (node.level - 1)]
                    base = ".".join(parent + ([base] if base else []))
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names]
            elif (
                isinstance(node, ast.Call)
                and getattr(node.func, "attr", getattr(node.func, "id", "")) == "import_module"
                and node.args
                and isinstance(node.args[0], ast.Constant)
                and isinstance(node.args[0].value, str)
            ):
                targets = [node.args[0].value]
            graph[name] |= {t for t in targets if t in mods and t != name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_package_has_no_import_cycle():
    mods = modules()
    assert "codesign_jax.problem.core" in mods and "codesign_jax.sweep.lifting" in mods
    graph = import_graph(mods)
    assert cycles(graph) == [], "import cycles (each a set of modules importing each other)"


def test_layers_point_down():
    """tasks/ holds posture problems: it imports neither the problem layer nor its consumers;
    the problem layer imports none of its consumers."""
    graph = import_graph(modules())
    above_tasks = ("codesign_jax.problem", "codesign_jax.sweep", "codesign_jax.search", "codesign_jax.paper")
    consumers = ("codesign_jax.sweep", "codesign_jax.search", "codesign_jax.paper", "codesign_jax.viewer")
    consumers += ("codesign_jax.cli", "codesign_jax.collab")
    for m, targets in graph.items():
        if m.startswith("codesign_jax.tasks"):
            assert not [t for t in targets if t.startswith(above_tasks)], m
        if m.startswith("codesign_jax.problem"):
            assert not [t for t in targets if t.startswith(consumers)], m


def test_the_cycle_finder_finds_cycles(tmp_path):
    """The checker on a made-up package: a function-level import closing a loop is found."""
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from .sub import b\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "b.py").write_text("def f():\n    from ..a import x\n")
    (pkg / "c.py").write_text("import importlib\nimportlib.import_module('pkg.c2')\n")
    (pkg / "c2.py").write_text("from . import c\n")
    (pkg / "d.py").write_text("from . import a\n")
    mods = modules(pkg, "pkg")
    assert cycles(import_graph(mods)) == [["pkg.a", "pkg.sub.b"], ["pkg.c", "pkg.c2"]]
