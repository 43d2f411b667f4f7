"""The architecture's one-way data flow, checked by walking imports (ast, no execution)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _runtime_nodes(tree: ast.AST, facade: bool = False) -> list[ast.AST]:
    """Every node of `tree` but those under `if TYPE_CHECKING:` (imports for the type checker
    only: they never run), and for a `facade` (the package root `twin`, whose `twin.run`
    imports the pipeline when called, so that `import twin` stays light) those inside
    functions."""
    out: list[ast.AST] = []
    todo = [tree]
    while todo:
        node = todo.pop()
        out.append(node)
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            todo.extend(node.orelse)
            continue
        if facade and isinstance(node, ast.FunctionDef):
            continue
        todo.extend(ast.iter_child_nodes(node))
    return out


def _imports() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for package in ("twin", "controllers"):
        for path in (ROOT / package).rglob("*.py"):
            names: set[str] = set()
            tree = ast.parse(path.read_text(encoding="utf-8"))
            for node in _runtime_nodes(tree, facade=_module_name(path) == "twin"):
                if isinstance(node, ast.Import):
                    names.update(alias.name for alias in node.names)
                elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                    names.add(node.module)
            graph[_module_name(path)] = names
    return graph


def _reachable(graph: dict[str, set[str]], start: str) -> set[str]:
    """Every module imported, directly or through project modules, by `start`."""
    seen: set[str] = set()
    todo = [start]
    while todo:
        for name in graph.get(todo.pop(), set()):
            if name not in seen:
                seen.add(name)
                todo.append(name)
    return seen


GRAPH = _imports()


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import circles of `graph` among its own modules: its strongly connected components
    of more than one module, or a module that imports itself (Tarjan's algorithm)."""
    edges = {m: sorted(n for n in names if n in graph) for m, names in graph.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    circles: list[list[str]] = []

    def visit(module: str) -> None:
        index[module] = low[module] = len(index)
        stack.append(module)
        for other in edges[module]:
            if other not in index:
                visit(other)
                low[module] = min(low[module], low[other])
            elif other in stack:
                low[module] = min(low[module], index[other])
        if low[module] == index[module]:
            component = [stack.pop()]
            while component[-1] != module:
                component.append(stack.pop())
            if len(component) > 1 or module in edges[module]:
                circles.append(sorted(component))

    for module in sorted(edges):
        if module not in index:
            visit(module)
    return circles


def test_no_import_circle() -> None:
    """No module reaches itself through imports, those inside functions included (a deferred
    import is still a dependency): the layers depend one way."""
    assert _circles(GRAPH) == []


def test_the_circle_finder_sees_a_circle_through_three_modules() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set()}
    assert _circles(graph) == [["a", "b", "c"]]
    assert _circles({"a": {"b"}, "b": set()}) == []


#: The folders of `twin/` in the order data flows through them, lowest first (docs/architecture.md):
#: the equations and tables, what a run produces (declared), the scenario, the plants, what runs a
#: controller on a plant, what a run leaves, the library API, many runs, the command line.
LAYERS = (
    "twin.core", "twin.records", "twin.config", "twin.plants", "twin.engine", "twin.outputs",
    "twin.pipeline", "twin.experiments", "twin.cli",
)  # fmt: skip
#: Data packages (files only), by the layer that reads them.
DATA_LAYERS = {"twin.models": "twin.core", "twin.scenarios": "twin.config",
               "twin.sweeps": "twin.config"}  # fmt: skip


def layer_of(module: str) -> int | None:
    """The index in `LAYERS` of a module of `twin` (None for the facade `twin` itself)."""
    module = DATA_LAYERS.get(module, module)
    for i, prefix in enumerate(LAYERS):
        if module == prefix or module.startswith(prefix + "."):
            return i
    return None


def test_every_module_sits_in_a_folder_of_the_flow() -> None:
    homeless = [m for m in GRAPH if m.startswith("twin.") and layer_of(m) is None]
    assert homeless == []


def test_imports_go_down_the_folders_never_up() -> None:
    """A module imports only from its own folder or a lower one (deferred imports included):
    the core knows no scenario, the config no plant, a plant no loop, the loop no output, the
    outputs no experiment."""
    upward = []
    for module, names in GRAPH.items():
        here = layer_of(module)
        if here is None:
            continue
        for name in names:
            there = layer_of(name)
            if there is not None and there > here:
                upward.append(f"{module} ({LAYERS[here]}) imports {name} ({LAYERS[there]})")
    assert upward == []


def test_the_folder_rule_sees_an_upward_import() -> None:
    assert layer_of("twin.core.model") < layer_of("twin.plants.mujoco.plant")  # type: ignore[operator]
    assert layer_of("twin.scenarios") == layer_of("twin.config") and layer_of("twin") is None


def test_controllers_never_reach_mujoco() -> None:
    for module in [m for m in GRAPH if m.startswith("controllers")]:
        reached = _reachable(GRAPH, module)
        assert not any(n.split(".")[0] == "mujoco" for n in reached), (module, reached)


#: Of the twin package, what a controller may reach (directly or through other modules).
#: The model (and its kernel marker), the errors, the typed tables a controller declares
#: its parameters with, and what an observer knows of the sheet: the rigid sheet's geometry
#: and the ruck law it stands its ruck by (formulas, no simulator).
CONTROLLER_MAY_REACH = {
    "twin",
    "twin.core.model",
    "twin.core.kernel",
    "twin.core.errors",
    "twin.core.schema",
    "twin.core.sheet_geometry",
    "twin.core.contact_theory",
}


def test_controllers_reach_only_the_model_the_errors_and_the_schema() -> None:
    """Controllers reach neither a plant, the loop, the config nor any sink: of `twin`, only
    the analytic model, the errors, the schema and the sheet's geometry, transitively."""
    for module in [m for m in GRAPH if m.startswith("controllers")]:
        reached = {n for n in _reachable(GRAPH, module) if n.split(".")[0] == "twin"}
        assert reached <= CONTROLLER_MAY_REACH, (module, reached - CONTROLLER_MAY_REACH)


def test_plants_and_sinks_never_reach_a_controller() -> None:
    """Transitively: a plant or a sink that imports a module that imports a controller fails."""
    sinks = (
        "twin.records.summary",
        "twin.outputs.figures",
        "twin.outputs.report",
        "twin.outputs.recording",
        "twin.outputs.rerun_view",
    )
    modules = [m for m in GRAPH if m.startswith("twin.plant") or m in sinks] + ["twin.config"]
    for module in modules:
        reached = _reachable(GRAPH, module)
        assert not any(n.split(".")[0] == "controllers" for n in reached), (module, reached)


def test_the_walk_sees_through_intermediate_modules() -> None:
    """The reachability the tests above rely on: a -> b -> c is found from a."""
    graph = {"a": {"b"}, "b": {"c"}, "c": set()}
    assert _reachable(graph, "a") == {"b", "c"}


def test_model_is_free_of_simulators_and_sinks() -> None:
    reached = _reachable(GRAPH, "twin.core.model")
    for banned in ("mujoco", "matplotlib", "rerun", "mcap", "controllers"):
        assert not any(n.split(".")[0] == banned for n in reached), banned


def test_sinks_only_consume_records() -> None:
    """Summary, figures, reports and recorders read records, never a plant or the loop."""
    for module in (
        "twin.records.summary",
        "twin.outputs.figures",
        "twin.outputs.report",
        "twin.outputs.recording",
        "twin.outputs.rerun_view",
    ):
        banned = [n for n in _reachable(GRAPH, module)
                  if n.startswith(("twin.plants", "twin.engine.loop", "mujoco"))]  # fmt: skip
        assert banned == [], module


def test_every_module_has_a_docstring() -> None:
    for package in ("twin", "controllers", "tests"):
        for path in (ROOT / package).rglob("*.py"):
            tree = ast.parse(path.read_text(encoding="utf-8"))
            assert ast.get_docstring(tree), path


def test_the_wheel_lists_every_package() -> None:
    """pyproject.toml lists the packages (models/ is mapped onto twin.models): a package of
    the source tree missing there would be missing from the wheel (`make wheel-check`)."""
    import tomllib

    listed = set(
        tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    found = {
        ".".join(init.parent.relative_to(ROOT).parts)
        for package in ("twin", "controllers")
        for init in (ROOT / package).rglob("__init__.py")
    }
    assert found | {"twin.models"} == listed, found ^ listed


def test_the_command_line_and_the_plant_do_not_load_numba() -> None:
    """numba (0.4 s of start-up) is loaded by the compiled paths only (the analytic loops, the
    twin's compiled backend `twin.plants.mujoco.compiled`), when a run needs them: the command
    line (`twin scenarios`, bad input, `info`), the plant and its reference backend load none
    of it."""
    import subprocess
    import sys

    code = (
        "import sys, twin.cli, twin.plants.mujoco.plant, twin.plants.backend\n"
        "from twin.engine.loop import run_mujoco\n"
        "assert 'numba' not in sys.modules, sorted(m for m in sys.modules if 'numba' in m)[:5]\n"
        "import twin.engine.closed_loop\n"
        "assert 'numba' in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_importing_the_package_loads_no_simulator() -> None:
    """`import twin` (for `twin.run`, or for `controllers` reaching `twin.core.model`) loads neither
    mujoco, numba nor matplotlib: `twin.run` imports the pipeline when it is called."""
    import subprocess
    import sys

    code = (
        "import sys, twin\n"
        "heavy = [m for m in ('mujoco', 'numba', 'matplotlib') if m in sys.modules]\n"
        "assert not heavy, heavy\n"
        "assert callable(twin.run)\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


#: Underscored names that are public API: of the standard library, and the MuJoCo bindings'
#: raw pointer of a model or data (read in one place, `twin.plants.mujoco.raw.address`).
STDLIB_UNDERSCORED = {"os._exit", "mj._address"}


def test_no_module_reads_another_objects_private_state() -> None:
    """An attribute named `_x` is read only through `self` or `cls`: what one object needs of
    another (the compiled backend of the plant's, say) is its public, documented interface."""
    reaches = []
    for package in ("twin", "controllers"):
        for path in (ROOT / package).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if not (isinstance(node, ast.Attribute) and node.attr.startswith("_")):
                    continue
                owner = node.value
                if node.attr.startswith("__") or (
                    isinstance(owner, ast.Name) and owner.id in ("self", "cls")
                ):
                    continue
                if ast.unparse(node) not in STDLIB_UNDERSCORED:
                    reaches.append(f"{path.relative_to(ROOT)}:{node.lineno}: {ast.unparse(node)}")
    assert reaches == []
