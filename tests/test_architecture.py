"""The rooms of ``src/liftpath`` import one another in one direction only, and no modules import
each other in a circle. Every import counts, the lazy ones inside functions included."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "liftpath"

BASE = {"liftpath", "errors", "files", "validation", "geometry"}
"""modules every room may import; they import only one another"""

BELOW = {
    "site": set(),
    "crane": {"site"},
    "scene": {"crane"},
    "sweep": {"crane"},
    "liftplan": {"scene"},
    "env": {"sweep"},
    "shield": {"env"},
    "operator": {"env", "liftplan"},
    "policy": {"operator"},
    "learn": {"policy", "shield"},
    "plan": {"policy", "shield"},
    "evaluate": {"learn", "plan"},
    "report": {"evaluate"},
    "viewer": {"evaluate"},
    "commands": {"report", "viewer"},
    "cli": {"commands"},
    "__main__": {"cli"},
}
"""the rooms directly below each room; it may import those and everything below them"""


def allowed(room: str) -> set[str]:
    """Every room that ``room`` may import: the base, and the rooms below it, transitively."""
    out, todo = set(BASE), list(BELOW[room])
    while todo:
        lower = todo.pop()
        if lower not in out:
            out.add(lower)
            todo.extend(BELOW[lower])
    return out


def module_name(package: Path, path: Path) -> str:
    parts = list(path.relative_to(package.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def room(module: str) -> str:
    """``liftpath.plan.lift`` -> ``plan``; ``liftpath.scene`` -> ``scene``; the package itself ->
    ``liftpath``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def imports(package: Path) -> dict[str, set[str]]:
    """Each module of the package -> the liftpath modules it imports anywhere in its file."""
    modules = {module_name(package, p): p for p in package.rglob("*.py")}
    out = {}
    for name, path in modules.items():
        found = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                found |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                for a in node.names:  # ``from liftpath.policy import networks``: the submodule
                    sub = f"{node.module}.{a.name}"
                    found.add(sub if sub in modules else node.module)
        out[name] = {m for m in found if m.split(".")[0] == "liftpath" and m != name}
    return out


def back_edges(package: Path) -> list[str]:
    """``a -> b`` for every import of a room not below the importing one."""
    bad = []
    for module, targets in sorted(imports(package).items()):
        here = room(module)
        lower = BASE if here in BASE else allowed(here)
        bad += [f"{module} -> {t}" for t in sorted(targets) if room(t) not in lower | {here}]
    return bad


def circles(package: Path) -> list[list[str]]:
    """The groups of modules that import one another in a circle (strongly connected, Tarjan)."""
    graph = imports(package)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph.get(v, ()):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while (w := stack.pop()) != v:
                group.append(w)
            if group:
                found.append(sorted([v, *group]))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_every_room_has_a_place_in_the_order():
    rooms = {room(m) for m in imports(PACKAGE)}
    assert rooms <= BASE | set(BELOW), f"place these rooms in BELOW: {rooms - BASE - set(BELOW)}"
    for name in BELOW:  # the order itself has no circle
        assert name not in set().union(*(allowed(r) for r in BELOW[name]))


def test_rooms_import_only_the_rooms_below_them():
    assert back_edges(PACKAGE) == []


def test_no_modules_import_each_other_in_a_circle():
    assert circles(PACKAGE) == []


@pytest.fixture
def tangled(tmp_path):
    """A package where the site imports a planner, and two planner modules import each other."""
    package = tmp_path / "liftpath"
    for folder in ("site", "plan"):
        (package / folder).mkdir(parents=True)
        (package / folder / "__init__.py").write_text("")
    (package / "__init__.py").write_text("")
    (package / "site" / "model.py").write_text("def f():\n    from liftpath.plan import lift\n")
    (package / "plan" / "lift.py").write_text("from liftpath.plan.rrt import grow\n")
    (package / "plan" / "rrt.py").write_text("import liftpath.plan.lift\n")
    return package


def test_the_checks_find_a_back_edge_and_a_circle(tangled):
    assert back_edges(tangled) == ["liftpath.site.model -> liftpath.plan.lift"]
    assert circles(tangled) == [["liftpath.plan.lift", "liftpath.plan.rrt"]]
