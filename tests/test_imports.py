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


def imported_module(node: ast.ImportFrom, name: str, is_pkg: bool) -> str:
    """The absolute module of ``from ... import`` in module ``name`` (relative levels resolved)."""
    base = node.module or ""
    if node.level:
        parent = name.split(".") if is_pkg else name.split(".")[:-1]
        parent = parent[: len(parent) - (node.level - 1)]
        base = ".".join(parent + ([base] if base else []))
    return base


def import_graph(mods: dict[str, tuple[Path, bool]]) -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for name, (path, is_pkg) in mods.items():
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = imported_module(node, name, is_pkg)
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


# ---- private names ---------------------------------------------------------------------------
#: Namedtuple methods and fields: public API despite the underscore.
NAMEDTUPLE_API = {"_replace", "_asdict", "_fields", "_make", "_field_defaults"}
#: Other libraries' fields read off their objects: an MJX model's backend fields (``mjx.Model._impl``).
FOREIGN_FIELDS = {"_impl"}


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _defined_names(tree: ast.AST) -> set[str]:
    """Every name a module defines or binds: functions, classes, assignments, attributes it sets on
    ``self`` or ``cls``, arguments (a class's private attribute used by its own module is fine)."""
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            out.add(node.name)
        elif (
            isinstance(node, ast.Attribute)
            and isinstance(node.ctx, ast.Store)
            and isinstance(node.value, ast.Name)
            and node.value.id in ("self", "cls")
        ):
            out.add(node.attr)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            out.add(node.id)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out.add(node.target.id)
        elif isinstance(node, ast.arg):
            out.add(node.arg)
    return out


def private_uses(mods: dict[str, tuple[Path, bool]], package: str = PACKAGE) -> list[str]:
    """Uses of another module's private names, as ``module: what``.

    A private module (``pkg._m``) may be imported by the modules of its package ``pkg``; a
    private name (``_f``) of a module may be used by that module only: imported by name, or
    read or written as an attribute (``obj._f``) in a module that does not define it.
    Attributes of modules outside the package (``argparse._SubParsersAction``) are not ours.
    """
    found = []
    for name, (path, is_pkg) in mods.items():
        tree = ast.parse(path.read_text(), str(path))
        own = _defined_names(tree)
        here = name if is_pkg else name.rsplit(".", 1)[0]
        external: set[str] = set()  # names bound to modules outside the package
        for node in ast.walk(tree):
            targets: list[tuple[str, str]] = []  # (dotted module path, name imported from it or "")
            if isinstance(node, ast.Import):
                for a in node.names:
                    if not a.name.startswith(package):
                        external.add((a.asname or a.name).split(".")[0])
                    targets.append((a.name, ""))
            elif isinstance(node, ast.ImportFrom):
                base = imported_module(node, name, is_pkg)
                if not base.startswith(package):
                    external.update(a.asname or a.name for a in node.names)
                    continue
                targets = [(base, a.name) for a in node.names]
            for module, imported in targets:
                if not module.startswith(package):
                    continue
                parts = module.split(".")
                for i, part in enumerate(parts):  # a private module on the path: only its package's modules
                    owner = ".".join(parts[:i])
                    if _private(part) and not (here == owner or here.startswith(owner + ".")):
                        found.append(f"{name}: imports {module}")
                if imported and _private(imported):
                    full = f"{module}.{imported}"
                    if full in mods:  # a private module imported by name
                        if not (here == module or here.startswith(module + ".")):
                            found.append(f"{name}: imports {full}")
                    else:
                        found.append(f"{name}: imports {module}.{imported}")
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and _private(node.attr)
                and node.attr not in NAMEDTUPLE_API | FOREIGN_FIELDS
            ):
                base = node.value
                while isinstance(base, ast.Attribute):
                    base = base.value
                if isinstance(base, ast.Name) and base.id in external:
                    continue
                if node.attr not in own:
                    found.append(f"{name}: uses {ast.unparse(node)}")
    return sorted(set(found))


#: Private names still used across modules in files changed elsewhere at the same time
#: (each to be made public or moved; this list only shrinks).
KNOWN_PRIVATE_USES: set[str] = set()


def test_no_module_uses_another_modules_private_names():
    uses = set(private_uses(modules()))
    assert uses - KNOWN_PRIVATE_USES == set(), "private names used outside their module"
    assert KNOWN_PRIVATE_USES <= uses, "a known use is gone: remove it from KNOWN_PRIVATE_USES"


def test_the_private_name_checker_finds_private_uses(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("from . import _m\n")  # its own package's private module: fine
    (pkg / "_m.py").write_text("def f():\n    pass\n")
    (pkg / "a.py").write_text(
        "class A:\n    def __init__(self):\n        self._x = 1\n\n    def y(self):\n        return self._x\n"
    )
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "_h.py").write_text("_SECRET = 1\n")
    (pkg / "sub" / "b.py").write_text(
        "import argparse\nfrom .._m import f\nfrom ._h import _SECRET\nfrom ..a import A\n\n"
        "def g(p):\n    p._cache = {}\n    return A()._x, argparse._SubParsersAction, p._asdict()\n"
    )
    (pkg / "c.py").write_text("from .sub._h import _SECRET\n")
    assert private_uses(modules(pkg, "pkg"), "pkg") == [
        "pkg.c: imports pkg.sub._h",
        "pkg.c: imports pkg.sub._h._SECRET",
        "pkg.sub.b: imports pkg.sub._h._SECRET",
        "pkg.sub.b: uses A()._x",
        "pkg.sub.b: uses p._cache",
    ]


# ---- one builder, one definition ---------------------------------------------------------------
def _calls_and_definitions(mods: dict[str, tuple[Path, bool]]):
    """({function name: modules calling it}, {function name: modules defining it}) over the package."""
    calls: dict[str, set[str]] = {}
    defs: dict[str, set[str]] = {}
    for name, (path, _) in mods.items():
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Call):
                fn = getattr(node.func, "attr", getattr(node.func, "id", None))
                if fn:
                    calls.setdefault(fn, set()).add(name)
            elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                defs.setdefault(node.name, set()).add(name)
    return calls, defs


def test_one_builder_and_one_definition_of_each_robot_metric_and_verdict():
    calls, defs = _calls_and_definitions(modules())
    assert calls["make_problem"] == {"codesign_jax.problem.core"}  # build_problem only
    assert calls["build_problem"] >= {"codesign_jax.viewer.solved", "codesign_jax.paper", "codesign_jax.sweep.lifting"}
    owners = {
        "robot_mass": "codesign_jax.robot_metrics",
        "standing_height": "codesign_jax.robot_metrics",
        "com_height_zero": "codesign_jax.robot_metrics",
        "standing_statics": "codesign_jax.robot_metrics",
        "standing_torques": "codesign_jax.robot_metrics",
        "l5s1_below": "codesign_jax.problem.verdicts",
    }
    for fn, owner in owners.items():
        assert defs[fn] == {owner}, f"{fn} defined in {sorted(defs[fn])}"
    # Nothing else computes a standing height or a fitness of its own.
    assert "design_fitness" not in defs and "_highest_and_sole" not in defs
