"""The package's shape: no import circles, plants that are dynamics only, one equation index."""

import ast
import re
from pathlib import Path

import replearn
from replearn.controllers import controller_classes

PACKAGE = Path(replearn.__file__).parent


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> set[str]:
    """Every replearn module a file imports, at the top or inside a function (not for types)."""
    found = set()
    tree = ast.parse(path.read_text())
    typing_only = {
        id(n)
        for block in ast.walk(tree)
        if isinstance(block, ast.If) and ast.unparse(block.test) == "TYPE_CHECKING"
        for n in ast.walk(block)
    }
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("replearn")}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module.startswith("replearn"):
                found.add(node.module)
                for a in node.names:  # `from replearn.plants import rigid` names a module
                    if (PACKAGE.parent / f"{node.module}.{a.name}".replace(".", "/")).exists():
                        found.add(f"{node.module}.{a.name}")
    return found


def _graph() -> dict[str, set[str]]:
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        targets = set()
        for imported in _imports(path):
            # importing a.b.c runs a/__init__ and a/b/__init__ too, but those are not what
            # the module asked for: the edge is to the module itself.
            if imported in modules and imported != name:
                targets.add(imported)
        graph[name] = targets
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v: str) -> None:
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

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_no_module_imports_one_that_imports_it_back():
    graph = _graph()
    assert "replearn.scenarios.wall" in graph  # the walk found the package
    assert _cycles(graph) == []


def test_plant_modules_are_dynamics_only():
    """No plant parses text or solves inverse kinematics; nothing there builds scenarios."""
    for path in (PACKAGE / "plants").glob("*.py"):
        text = path.read_text()
        imports = _imports(path)
        assert not any(m.startswith(("replearn.scenarios", "replearn.ik")) for m in imports)
        assert "import re\n" not in text, path.name
        assert not re.search(r"^def (parse_|solve_|setup_|start_|path_)", text, re.M), path.name


def test_the_scenarios_hold_the_grammar_and_the_retry_loops_catch_only_unreachable():
    for path in (PACKAGE / "scenarios").glob("*.py"):
        text = path.read_text()
        assert "except ReplearnError" not in text, path.name


def test_every_law_names_its_equations_and_a_search_finds_the_code():
    labelled = re.compile(r"^\(\d+\.\d+\)$")
    for name, cls in controller_classes().items():
        if not cls.__module__.startswith("replearn."):
            continue  # a user's registered law
        assert cls.equations or cls.source, name
        assert all(labelled.match(e) for e in cls.equations), (name, cls.equations)
    pd_ff = controller_classes()["pd-feedforward"]
    assert "(2.18)" in pd_ff.equations  # expanded from "(2.16)-(2.20)"


def test_every_plant_names_its_equations():
    from replearn.plants.constrained import ConstrainedPlant
    from replearn.plants.contact import ContactPlant
    from replearn.plants.flexible import FlexiblePlant
    from replearn.plants.rigid import RigidPlant

    assert RigidPlant.equations == ("(4.1)",)
    assert FlexiblePlant.equations == ("(6.1)", "(6.2)")
    assert "(5.7)" in ConstrainedPlant.equations and "(9.20)" in ContactPlant.equations
