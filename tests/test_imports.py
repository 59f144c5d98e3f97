"""The import graph of ``src/ipmc``: no cycle anywhere, and the one-way layering of the design.

The graph is read from the source by AST (nothing is imported): every ``import`` and
``from … import`` statement counts, at module level and inside functions (lazy imports), in
absolute and relative form (``from . import x``, ``from ..walker import y``); importing
``a.b.c`` also runs the ``__init__`` of ``a`` and ``a.b``, so those packages count as imported
too (except the importer's own ancestors, which Python has initialised already). Statements
under ``if TYPE_CHECKING:`` are exempt (they never run).

Layering (the lead's architecture decision, design.md §1–2): each top-level unit of the
package may import only the units listed for it in ``ALLOWED``; level 0 imports nothing above
level 0; robots never import ``doping``; ``figures`` sits below ``cli``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PKG = "ipmc"

LEVEL0 = frozenset(
    {"errors", "_validate", "_json", "_lti", "_rk4", "_numba_cache", "_numba_gc", "drives"}
)
ROOT = "ipmc"  # the package's own __init__ (and its version lookup)

ALLOWED: dict[str, frozenset[str]] = {
    **{name: LEVEL0 for name in LEVEL0},
    ROOT: LEVEL0,
    "actuator": LEVEL0,
    "identify": LEVEL0 | {"actuator"},
    "servo": LEVEL0 | {"identify", "actuator"},
    "sweep": LEVEL0,
    "poincare": LEVEL0 | {"sweep"},
    "walker": LEVEL0 | {"actuator", "poincare", "sweep"},
    "swimmer": LEVEL0 | {"actuator", "sweep"},
    "doping": LEVEL0 | {"actuator", "walker", "swimmer", "sweep"},
    "figures": LEVEL0
    | {"actuator", "identify", "servo", "sweep", "poincare", "walker", "swimmer", "doping"},
    "cli": LEVEL0
    | {
        "actuator",
        "identify",
        "servo",
        "sweep",
        "poincare",
        "walker",
        "swimmer",
        "doping",
        "figures",
    },
    "__main__": frozenset({"cli"}),
}

# Edges that break the layering today and are being removed on another branch, each with
# the issue that removes it: (importer module, imported module) -> reason. Every entry must
# still exist (a stale one fails), so the lead deletes each at merge.
KNOWN_VIOLATIONS: dict[tuple[str, str], str] = {}


def _module_name(path: Path, src: Path) -> str:
    rel = path.relative_to(src).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules(src: Path) -> dict[str, Path]:
    return {_module_name(p, src): p for p in sorted((src / PKG).rglob("*.py"))}


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _import_nodes(tree: ast.AST):
    """Import statements, skipping the bodies of ``if TYPE_CHECKING:`` blocks."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            stack.extend(node.orelse)
            continue
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        stack.extend(ast.iter_child_nodes(node))


def _resolve(module: str, is_pkg: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_pkg else module.split(".")[:-1]
    if node.level > 1:
        base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _targets(module: str, path: Path, known: dict[str, Path]) -> set[str]:
    """The ipmc modules ``module`` imports (submodules named in ``from x import y`` included)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    is_pkg = path.name == "__init__.py"
    out: set[str] = set()
    for node in _import_nodes(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            base = _resolve(module, is_pkg, node)
            names = [base]
            names += [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in known]
        for name in names:
            if name != PKG and not name.startswith(PKG + "."):
                continue
            # the module itself (or the nearest existing parent, e.g. for a name in __init__)
            while name and name not in known:
                name = name.rpartition(".")[0]
            if not name:
                continue
            # importing a.b.c runs a and a.b first (unless they are the importer's ancestors)
            parts = name.split(".")
            for k in range(1, len(parts) + 1):
                anc = ".".join(parts[:k])
                if anc != module and not (module + ".").startswith(anc + "."):
                    out.add(anc)
    out.discard(module)
    return out


def import_graph(src: Path = SRC) -> dict[str, set[str]]:
    """Module -> the ipmc modules it imports (see the module docstring)."""
    known = _modules(src)
    return {m: _targets(m, p, known) for m, p in known.items()}


def _unit(module: str) -> str:
    parts = module.split(".")
    return ROOT if len(parts) == 1 else parts[1]


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on: set[str] = set()
    stack: list[str] = []
    out: list[list[str]] = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        x = stack.pop()
                        on.discard(x)
                        comp.append(x)
                        if x == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
                continue
            if w not in graph:
                continue
            if w not in index:
                index[w] = low[w] = counter
                counter += 1
                stack.append(w)
                on.add(w)
                work.append((w, iter(sorted(graph[w]))))
            elif w in on:
                low[v] = min(low[v], index[w])
    return out


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    return import_graph()


def test_the_graph_reader_sees_every_import_form(tmp_path):
    """The reader itself, on a toy package: lazy, relative, ``from . import``, parents, TYPE_CHECKING."""
    pkg = tmp_path / PKG
    (pkg / "a").mkdir(parents=True)
    (pkg / "b").mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a" / "__init__.py").write_text("from . import x\n")
    (pkg / "a" / "x.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from ipmc.b import z\n"
        "def f():\n    from ..b.y import g\n"
    )
    (pkg / "b" / "__init__.py").write_text("")
    (pkg / "b" / "y.py").write_text("import ipmc.a.x\n")
    (pkg / "b" / "z.py").write_text("")
    g = import_graph(tmp_path)
    assert g["ipmc.a"] == {"ipmc.a.x"}
    assert g["ipmc.a.x"] == {"ipmc.b", "ipmc.b.y"}  # lazy + relative; TYPE_CHECKING skipped
    assert g["ipmc.b.y"] == {"ipmc.a", "ipmc.a.x"}  # the parent package's __init__ runs too
    assert _cycles(g) == [["ipmc.a", "ipmc.a.x", "ipmc.b.y"]]


def test_no_import_cycle(graph):
    cycles = _cycles(graph)
    assert not cycles, "import cycles in src/ipmc (lazy imports included):\n" + "\n".join(
        " <-> ".join(c) for c in cycles
    )


def test_every_unit_has_a_layer(graph):
    units = {_unit(m) for m in graph}
    missing = sorted(units - set(ALLOWED))
    assert not missing, f"top-level modules without a layer in ALLOWED: {missing}"


def test_layering_is_one_way(graph):
    bad = []
    for mod, targets in sorted(graph.items()):
        u = _unit(mod)
        for t in sorted(targets):
            v = _unit(t)
            if v == u or v == ROOT or v in ALLOWED.get(u, frozenset()):
                continue
            if (mod, t) in KNOWN_VIOLATIONS:
                continue
            bad.append(f"{mod} -> {t} ({u} may import only {sorted(ALLOWED.get(u, ()))})")
    assert not bad, "layering violations:\n" + "\n".join(bad)


def test_known_violations_still_exist(graph):
    stale = [edge for edge in KNOWN_VIOLATIONS if edge[1] not in graph.get(edge[0], set())]
    assert not stale, f"remove these fixed edges from KNOWN_VIOLATIONS: {stale}"


def test_the_root_package_imports_level0_only(graph):
    # `import ipmc` must stay light (the CLI's start-up, issue 15): only level-0 modules
    assert {_unit(t) for t in graph[PKG]} <= LEVEL0
