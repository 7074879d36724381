"""The package's layers, checked on its source: no import cycle anywhere, and no module
importing a layer above its own (function-local imports included)."""

import ast
from pathlib import Path

import pytest

CORE = Path(__file__).resolve().parent.parent / "core" / "ridepsd"
ROS = Path(__file__).resolve().parent.parent / "ros_pkg" / "ridepsd_ros"

# lowest first; a module may import its own layer and the ones before it
LAYERS = [
    ("base", ("ridepsd._version", "ridepsd.errors", "ridepsd.progress")),
    ("model", ("ridepsd.model",)),
    ("shared", ("ridepsd.grids", "ridepsd.results")),
    ("solvers", ("ridepsd.solvers",)),
    ("indicators and estimation", ("ridepsd.indicators", "ridepsd.estimation")),
    ("online", ("ridepsd.online",)),
    ("studies", ("ridepsd.studies",)),
    ("applications", ("ridepsd.app",)),
    ("public API", ("ridepsd",)),
    ("ROS package", ("ridepsd_ros",)),
]
FRAMEWORKS = ("rclpy", "rosbags", "mcap", "std_msgs", "diagnostic_msgs", "ridepsd_ros")


def _module_name(path: Path, root: Path, package: str) -> str:
    parts = path.relative_to(root).with_suffix("").parts
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join((package, *parts))


def _imports(path: Path, name: str) -> set[str]:
    """Every module ``name`` imports (absolute names; relative ones resolved)."""
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[: len(anchor) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names)
    return found


def _graph():
    modules = {}
    for root, package in ((CORE, "ridepsd"), (ROS, "ridepsd_ros")):
        for path in sorted(root.rglob("*.py")):
            modules[_module_name(path, root, package)] = path
    return {
        name: {m for m in _imports(path, name) if m in modules and m != name}
        for name, path in modules.items()
    }, modules


def _layer(module: str) -> int:
    best = None
    for rank, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if module == prefix or module.startswith(prefix + "."):
                if best is None or len(prefix) > best[1]:
                    best = (rank, len(prefix))
    return best[0]


GRAPH, MODULES = _graph()


def test_the_package_has_every_layer_and_nothing_outside_them():
    assert len(MODULES) > 30
    for name in MODULES:
        _layer(name)  # raises TypeError for a module outside every layer


@pytest.mark.parametrize("name", sorted(GRAPH))
def test_no_module_imports_a_higher_layer(name):
    higher = [
        f"{m} ({LAYERS[_layer(m)][0]})" for m in sorted(GRAPH[name]) if _layer(m) > _layer(name)
    ]
    assert not higher, f"{name} ({LAYERS[_layer(name)][0]}) imports {higher}"


def _cycles(graph) -> list[list[str]]:
    """Every cycle a depth-first walk of ``graph`` (module -> imported modules) meets."""
    state, stack, cycles = {}, [], []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == "open":
                cycles.append([*stack[stack.index(nxt) :], nxt])
            elif nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node)
    return cycles


def test_there_is_no_import_cycle():
    cycles = _cycles(GRAPH)
    assert not cycles, " ; ".join(" -> ".join(c) for c in cycles)


def test_the_core_never_imports_ros():
    for name, path in MODULES.items():
        if name.startswith("ridepsd."):
            used = {m.split(".")[0] for m in _imports(path, name)}
            assert not used & set(FRAMEWORKS), f"{name} imports {sorted(used & set(FRAMEWORKS))}"


def test_a_cycle_and_an_upward_import_would_be_caught(tmp_path):
    # the checks above must be able to fail: a two-module cycle and a model module
    # importing the online layer, written out and parsed the same way
    (tmp_path / "a.py").write_text("from ridepsd.online import predictor\nimport ridepsd.b\n")
    (tmp_path / "b.py").write_text("from . import a\n")
    assert "ridepsd.online.predictor" in _imports(tmp_path / "a.py", "ridepsd.model.a")
    assert "ridepsd.model.a" in _imports(tmp_path / "b.py", "ridepsd.model.b")
    assert _layer("ridepsd.online.predictor") > _layer("ridepsd.model.a")
    graph = {"ridepsd.model.a": {"ridepsd.model.b"}, "ridepsd.model.b": {"ridepsd.model.a"}}
    assert _cycles(graph) == [["ridepsd.model.a", "ridepsd.model.b", "ridepsd.model.a"]]


def test_the_ros_layer_stays_thin():
    # the node is parameters -> session -> publishers (the logic is the core's), and no
    # function of the ROS package is longer than a screen
    assert len((ROS / "node.py").read_text().splitlines()) <= 250
    long = []
    for path in sorted(ROS.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef) and node.end_lineno - node.lineno + 1 > 60:
                long.append(f"{path.name}:{node.name}")
    assert long == []


def test_the_ros_layer_holds_no_physics():
    # no solver, model or estimator is called from the ROS package: it reaches them
    # through the session, the configuration and the outputs
    physics = ("ridepsd.solvers", "ridepsd.indicators.comfort", "ridepsd.indicators.safety")
    found = {
        f"{path.name}: {module}"
        for path in sorted(ROS.rglob("*.py"))
        for module in _imports(path, _module_name(path, ROS, "ridepsd_ros"))
        if module.startswith(physics)
    }
    assert found == set()
