"""The package layout, read from the source with ``ast``: import direction, cycles, sizes.

Every ``import`` counts, also those inside functions and under ``if TYPE_CHECKING:``:
a local import hides a dependency from a reader, not from the layout.
"""

from __future__ import annotations

import ast
from collections.abc import Callable, Iterable, Mapping
from functools import cache
from pathlib import Path
from typing import Any

import pytest

APP = Path(__file__).resolve().parents[1] / "app"
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 60

# Known offenders, which other work is removing at present: the full checks below are
# expected to fail while one is listed (xfail, not strict), and the "but" checks keep any
# new offender out. Empty the sets as they go.
KNOWN_CYCLES: frozenset[tuple[str, ...]] = frozenset()
LONG_MODULES: frozenset[str] = frozenset()
LONG_FUNCTIONS: frozenset[str] = frozenset()


def module_name(path: Path, root: Path = APP) -> str:
    """``app/translator/store/folder.py`` -> ``app.translator.store.folder``."""
    parts = path.relative_to(root.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


@cache
def modules(root: Path = APP) -> dict[str, Path]:
    return {module_name(p, root): p for p in sorted(root.rglob("*.py"))}


@cache
def tree(path: Path) -> ast.Module:
    return ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


def imported(name: str, path: Path, known: Iterable[str]) -> set[str]:
    """The modules of ``known`` that ``name`` imports, wherever the import statement is.

    ``from package import thing`` names the submodule ``package.thing`` when there is one,
    else the package itself.
    """
    known = set(known)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(tree(path)):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base
                       for alias in node.names]
        else:
            continue
        for target in targets:
            while target and target not in known:  # ``import a.b.c`` of a non-module name
                target = target.rpartition(".")[0]
            if target and target != name:
                out.add(target)
    return out


@cache
def graph(root: Path = APP) -> dict[str, frozenset[str]]:
    mods = modules(root)
    return {name: frozenset(imported(name, path, mods)) for name, path in mods.items()}


def cycles(edges: Mapping[str, Iterable[str]]) -> list[list[str]]:
    """One cycle (``[a, b, ..., a]``) for each strongly connected group of modules."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's algorithm
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return [_cycle_in(group, edges) for group in groups]


def _cycle_in(group: list[str], edges: Mapping[str, Iterable[str]]) -> list[str]:
    """A shortest cycle through the group's first module, by breadth-first search."""
    members, start = set(group), group[0]
    parent: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(edges.get(v, ())):
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(parent[path[-1]])
                    return [start, *reversed(path[:-1]), start]
                if w in members and w not in parent:
                    parent[w] = v
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f"no cycle through {start}")  # a group always has one


def reachable(edges: Mapping[str, Iterable[str]], start: str) -> set[str]:
    seen, todo = set(), [start]
    while todo:
        for w in edges.get(todo.pop(), ()):
            if w not in seen:
                seen.add(w)
                todo.append(w)
    return seen


def _in(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def forbidden(edges: Mapping[str, Iterable[str]], sources: Iterable[str], banned: str
              ) -> list[str]:
    """``source -> ... -> module`` for every source that reaches ``banned``, directly or
    through other modules."""
    out = []
    for source in sorted(sources):
        hits = sorted(m for m in reachable(edges, source) if _in(m, banned))
        if hits:
            out.append(f"{source} -> {hits[0]}" + (f" (and {len(hits) - 1} more)"
                                                   if len(hits) > 1 else ""))
    return out


def long_functions(path: Path, name: str, limit: int = MAX_FUNCTION_LINES) -> list[str]:
    return [f"{name}.{node.name} ({node.end_lineno - node.lineno + 1} lines)"
            for node in ast.walk(tree(path))
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
            and node.end_lineno is not None and node.end_lineno - node.lineno + 1 > limit]


def _known(found: list[str], allowed: frozenset[str]) -> list[str]:
    """The offenders not listed as known: names are matched up to the size note."""
    return [f for f in found if f.split(" (")[0] not in allowed]


# -- the checks on app/ ------------------------------------------------------------------


@pytest.mark.xfail(bool(KNOWN_CYCLES), reason=f"being removed: {sorted(KNOWN_CYCLES)}",
                   strict=False)
def test_there_is_no_import_cycle() -> None:
    found = cycles(graph())
    assert not found, "import cycles:\n" + "\n".join(" -> ".join(c) for c in found)


def test_there_is_no_import_cycle_but_those_being_removed() -> None:
    found = [c for c in cycles(graph()) if tuple(c) not in KNOWN_CYCLES]
    assert not found, "import cycles:\n" + "\n".join(" -> ".join(c) for c in found)


def test_a_model_imports_neither_the_store_nor_training() -> None:
    edges = graph()
    assert edges["app.translator.models.ensemble"]  # the module is there, and parsed
    bad = [f"{m} -> {w}" for m in sorted(edges) if _in(m, "app.translator.models")
           for w in sorted(edges[m]) if _in(w, "app.translator.store")
           or _in(w, "app.translator.training") or _in(w, "app.experiments")]
    assert not bad, "models import the store or training:\n" + "\n".join(bad)


def test_serving_and_training_never_import_the_experiments() -> None:
    edges = graph()
    sources = [m for m in edges if _in(m, "app.service") or _in(m, "app.translator.training")
               or m == "app.translator.api"]
    assert "app.translator.api" in sources and any(_in(m, "app.service") for m in sources)
    bad = forbidden(edges, sources, "app.experiments")
    assert not bad, "these reach app.experiments:\n" + "\n".join(bad)


def test_maps_and_graph_never_import_drawing() -> None:
    edges = graph()
    sources = [m for m in edges if _in(m, "app.maps") or _in(m, "app.graph")]
    bad = forbidden(edges, sources, "app.drawing")
    assert not bad, "these reach app.drawing:\n" + "\n".join(bad)
    assert any(_in(w, "app.maps") or _in(w, "app.graph")
               for m, out in edges.items() if _in(m, "app.drawing") for w in out)


def _long_modules() -> list[str]:
    out = []
    for name, path in modules().items():
        lines = len(path.read_text(encoding="utf-8").splitlines())
        if lines > MAX_MODULE_LINES:
            out.append(f"{name} ({lines} lines)")
    return out


def _long_functions() -> list[str]:
    return [f for name, path in modules().items() for f in long_functions(path, name)]


def _sizes(marked: bool) -> list[Any]:
    """The two size checks, each xfail (``marked``) while it has known offenders."""
    checks = ((f"modules over {MAX_MODULE_LINES} lines", _long_modules, LONG_MODULES),
              (f"functions over {MAX_FUNCTION_LINES} lines", _long_functions, LONG_FUNCTIONS))
    return [pytest.param(what, find, known, id=what.split()[0], marks=[pytest.mark.xfail(
        reason=f"being split: {sorted(known)}", strict=False)] if marked and known else [])
        for what, find, known in checks]


@pytest.mark.parametrize(("what", "find", "known"), _sizes(marked=True))
def test_no_module_or_function_is_too_long(what: str, find: Callable[[], list[str]],
                                           known: frozenset[str]) -> None:
    found = find()
    assert not found, f"{what}:\n" + "\n".join(found)


@pytest.mark.parametrize(("what", "find", "known"), _sizes(marked=False))
def test_none_is_too_long_but_those_being_split(what: str, find: Callable[[], list[str]],
                                               known: frozenset[str]) -> None:
    found = _known(find(), known)
    assert not found, f"{what}:\n" + "\n".join(found)


# -- the checks check: a small package written for each --------------------------------


def _package(root: Path, files: Mapping[str, str]) -> Path:
    for rel, text in files.items():
        path = root / "app" / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    return root / "app"


def test_a_cycle_hidden_in_a_function_or_under_type_checking_is_found(tmp_path: Path) -> None:
    app = _package(tmp_path, {
        "__init__.py": "",
        "a.py": "def f():\n    from app.b import g\n    return g\n",
        "b.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from app import c\n",
        "c.py": "from . import a\n",
        "d.py": "import app.a\n",
    })
    edges = graph(app)
    assert edges["app.a"] == {"app.b"} and edges["app.c"] == {"app.a"}
    assert edges["app.d"] == {"app.a"}
    assert cycles(edges) == [["app.a", "app.b", "app.c", "app.a"]]
    assert forbidden(edges, ["app.d"], "app.c") == ["app.d -> app.c"]
    assert cycles({"x": ["y"], "y": []}) == []


def test_long_functions_are_counted_to_their_last_line(tmp_path: Path) -> None:
    body = "".join(f"    x{i} = {i}\n" for i in range(60))
    app = _package(tmp_path, {"__init__.py": "", "m.py": f"def long():\n{body}\n"
                              "def short():\n    return 1\n"})
    assert long_functions(app / "m.py", "app.m") == ["app.m.long (61 lines)"]
    assert _known(["app.m.long (61 lines)"], frozenset({"app.m.long"})) == []
