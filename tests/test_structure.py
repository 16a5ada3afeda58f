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


def _imports(path: Path, typing_too: bool = False) -> set[str]:
    """Every replearn module a file imports, at the top or inside a function.

    Imports under ``if TYPE_CHECKING:`` count only with ``typing_too``.
    """
    found = set()
    tree = ast.parse(path.read_text())
    typing_only = {
        id(n)
        for block in ast.walk(tree)
        if isinstance(block, ast.If) and ast.unparse(block.test) == "TYPE_CHECKING"
        for n in ast.walk(block)
    }
    for node in ast.walk(tree):
        if id(node) in typing_only and not typing_too:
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


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in PACKAGE.rglob("*.py")}


def _graph(typing_too: bool = True) -> dict[str, set[str]]:
    modules = _modules()
    graph = {}
    for name, path in modules.items():
        targets = set()
        for imported in _imports(path, typing_too):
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


#: The layers, bottom first: a module imports only from its own layer or the ones below
#: (type-only imports included). docs/architecture.md draws the same picture.
LAYERS = (
    # the root error, options, files read and written behind one wall
    ("replearn.errors", "replearn.options", "replearn._version", "replearn.fileio"),
    ("replearn.model",),  # the robot: URDF, dynamics, constraints, IK, inertia-scaled gains
    ("replearn.motion",),  # desired motion and force
    ("replearn.plants",),  # dynamics only
    ("replearn.scenarios",),  # the option grammar; starts and paths on surfaces and walls
    ("replearn.core",),  # the contracts: Task, Trial
    ("replearn.analysis", "replearn.nn"),  # the trial model, identification; the network
    ("replearn.controllers",),  # the laws, adapters, Q-filter, memories
    ("replearn.viz",),  # figures and MeshCat
    ("replearn.runs",),  # the run description, one trial, the loop, History, batch, check
    ("replearn.cases", "replearn.sweep"),  # the thesis cases; many runs on Dask
    ("replearn.cli", "replearn.equations"),  # the command line; the equation index
    ("replearn", "replearn._compat", "replearn.__main__"),  # the public names, old paths
)


def _layer(module: str) -> int:
    best = None
    for rank, members in enumerate(LAYERS):
        for m in members:
            if (module == m or module.startswith(m + ".")) and (
                best is None or len(m) > len(best[1])
            ):
                best = (rank, m)
    assert best is not None, f"{module} is in no layer of LAYERS"
    return best[0]


def test_no_module_imports_one_that_imports_it_back():
    graph = _graph(typing_too=True)
    assert "replearn.scenarios.wall" in graph  # the walk found the package
    assert _cycles(graph) == []


def test_imports_point_down_the_layers():
    up = [
        f"{a} (layer {_layer(a)}) imports {b} (layer {_layer(b)})"
        for a, targets in _graph(typing_too=True).items()
        for b in targets
        if _layer(b) > _layer(a)
    ]
    assert up == []


def test_the_package_is_small_at_the_top_and_no_file_is_long():
    top = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert len(top) <= 12, top
    long = {str(p.relative_to(PACKAGE)): n for p in PACKAGE.rglob("*.py")
            if (n := len(p.read_text().splitlines())) > 600}  # fmt: skip
    assert long == {}


def test_every_package_folder_is_installed():
    """pyproject.toml lists the packages by hand (robots/ maps to replearn.robots)."""
    import tomllib

    listed = set(tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text())["tool"][
        "setuptools"]["packages"])  # fmt: skip
    folders = {_module_name(p) for p in PACKAGE.rglob("__init__.py")}
    assert listed == folders | {"replearn.robots"}


def test_old_module_paths_warn_and_give_the_new_module():
    import importlib
    import sys
    import warnings

    from replearn._compat import MOVED

    for old, new in MOVED.items():
        sys.modules.pop(f"replearn.{old}", None)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            module = importlib.import_module(f"replearn.{old}")
        assert module is importlib.import_module(f"replearn.{new}"), old
        assert any(issubclass(w.category, DeprecationWarning) for w in caught), old
        assert module.__spec__.name == f"replearn.{new}"


def test_plant_modules_are_dynamics_only():
    """No plant parses text or solves inverse kinematics; nothing there builds scenarios."""
    for path in (PACKAGE / "plants").glob("*.py"):
        text = path.read_text()
        imports = _imports(path)
        assert not any(m.startswith(("replearn.scenarios", "replearn.model.ik")) for m in imports)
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


def test_the_check_knows_no_law_and_every_law_says_whether_it_is_checkable():
    """Laws own their analysis: check imports no law and tests no law's class."""
    from replearn.controllers.base import Controller

    path = PACKAGE / "runs" / "check.py"
    laws = {m for m in _imports(path, typing_too=True) if m.startswith("replearn.controllers.")}
    assert laws <= {"replearn.controllers.base"}, laws
    assert "isinstance" not in path.read_text()
    checkable = set()
    for name, cls in controller_classes().items():
        own = cls.learning_map is not Controller.learning_map
        assert own == (cls.frozen_map is not Controller.frozen_map), name
        if own:
            checkable.add(name)
        else:
            assert cls.not_checkable.strip(), name
    assert {"pd-feedforward", "arimoto-d", "norm-optimal", "gradient"} <= checkable


def test_the_plant_kinds_are_listed_once():
    """scenarios/kinds.py's table is the one place that names the kinds together."""
    from replearn.scenarios import KINDS

    assert list(KINDS) == ["rigid", "flexible", "constraint", "wall"]
    for path in PACKAGE.rglob("*.py"):
        if path == PACKAGE / "scenarios" / "kinds.py":
            continue
        for n, line in enumerate(path.read_text().splitlines(), 1):
            assert not ('"constraint"' in line and '"wall"' in line), f"{path.name}:{n}: {line}"


def test_a_plant_spec_is_read_once_when_the_config_is_made(monkeypatch):
    import replearn.scenarios.surface as surface
    from replearn.runs.api import build
    from replearn.runs.config import RunConfig

    config = RunConfig(robot="two_link_ch5", controller="pd", duration=0.05).with_changes(
        constraint="circle:c=0.6,0,0:r=0.6"
    )
    assert config.plant.parsed is not None

    def again(text):
        raise AssertionError("the spec was read again")

    monkeypatch.setattr(surface, "parse_surface", again)
    assert build(config).plant.constraint is not None


def test_docs_architecture_names_every_layer_in_order():
    """docs/architecture.md has a "## Layer N" heading per layer of LAYERS naming its modules."""
    text = (PACKAGE.parent / "docs" / "architecture.md").read_text()
    headings = re.findall(r"^## Layer (\d+): (.*)$", text, re.M)
    assert [int(n) for n, _ in headings] == list(range(len(LAYERS)))
    for (_, heading), members in zip(headings, LAYERS, strict=True):
        named = set(re.findall(r"`(replearn[\w.]*)`", heading))
        assert named == set(members), (heading, members)
