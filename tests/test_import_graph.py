"""The package's layers: the import graph of ``soppi_gym`` (every module parsed with ``ast``, module-level and
function-level imports alike) has no cycle, and no module imports from a layer above its own.

The layers, from the ground up (a module may import its own layer and the ones below):

0. ``core``: the algorithms, pure torch (and the planning-task contract, :mod:`soppi_gym.core.task`);
1. ``models`` and ``costs``: dynamics models and task costs;
2. ``envs``: Gymnasium envs and their planning tasks (a task names its reference policy, it builds none);
3. ``agents``: the SB3-style agents (an agent asks the env for its task and builds the reference tracker);
4. ``experiments``: episodes, metrics, records, reports, the Hydra app;
5. the entry points: the modules directly in ``soppi_gym/`` (``__main__``, ``report``, ``demo``,
   ``train_*``, ``convert_sb3``, the package's ``__init__``) and ``hydra_configs``.

A package's ``__init__`` belongs to its package's layer. Imports of ``soppi_gym`` modules inside functions
are refused (they hide edges: move the shared code down instead); third-party imports inside functions are
allowed only with a comment on their line or the line above saying why (an optional or heavy package).
A bare ``import soppi_gym`` (the package itself, for its ``__file__`` or ``__version__``; Python has run it
before any of its modules) is allowed from any layer, and still counts for cycles. Imports under
``if TYPE_CHECKING:`` count like any other: a cycle in annotations is still a cycle.
"""

from __future__ import annotations

import ast
import dataclasses
from dataclasses import dataclass
from pathlib import Path

import pytest

PACKAGE = "soppi_gym"
ROOT = Path(__file__).resolve().parent.parent / PACKAGE

LAYERS = {"core": 0, "models": 1, "costs": 1, "envs": 2, "agents": 3, "experiments": 4, "hydra_configs": 5}
"""The layer of each subpackage; modules directly in ``soppi_gym/`` are entry points (layer 5)."""
ENTRY = 5
LAYER_NAMES = {0: "core", 1: "models/costs", 2: "envs", 3: "agents", 4: "experiments", 5: "entry points"}


@dataclass(frozen=True)
class Edge:
    """One import of a ``soppi_gym`` module."""

    source: str
    target: str
    line: int
    in_function: bool
    bare_root: bool  # ``import soppi_gym`` itself
    type_only: bool  # under ``if TYPE_CHECKING:``


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(path): path for path in sorted(ROOT.rglob("*.py"))}


MODULES = _modules()
PACKAGES = {name for name, path in MODULES.items() if path.name == "__init__.py"}


def layer(module: str) -> int:
    """The layer of a ``soppi_gym`` module (see the module docstring)."""
    parts = module.split(".")
    if len(parts) == 1 or (len(parts) == 2 and module not in PACKAGES):
        return ENTRY
    if parts[1] not in LAYERS:
        raise AssertionError(f"{module}: the subpackage {parts[1]!r} has no layer; add it to LAYERS")
    return LAYERS[parts[1]]


def _resolve(module: str, node: ast.ImportFrom) -> str:
    # the absolute module of a (possibly relative) ``from ... import``
    if not node.level:
        return node.module or ""
    base = module.split(".")
    if MODULES[module].name != "__init__.py":
        base = base[:-1]
    base = base[: len(base) - node.level + 1]
    return ".".join([*base, node.module] if node.module else base)


def _is_type_checking(node: ast.AST) -> bool:
    # ``if TYPE_CHECKING:`` or ``if typing.TYPE_CHECKING:``
    if not isinstance(node, ast.If):
        return False
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(module: str, path: Path) -> tuple[list[Edge], list[tuple[int, str]]]:
    """The module's edges to ``soppi_gym`` modules, and its third-party imports inside functions
    (line, first name)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    edges: list[Edge] = []
    third_party: list[tuple[int, str]] = []

    def visit(node: ast.AST, in_function: bool, type_only: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inner = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, ast.Import):
                for alias in child.names:
                    if alias.name == PACKAGE or alias.name.startswith(PACKAGE + "."):
                        edges.append(Edge(module, alias.name, child.lineno, in_function, alias.name == PACKAGE,
                                          type_only))
                    elif in_function:
                        third_party.append((child.lineno, alias.name))
            elif isinstance(child, ast.ImportFrom):
                origin = _resolve(module, child)
                if origin == PACKAGE or origin.startswith(PACKAGE + "."):
                    for alias in child.names:
                        submodule = f"{origin}.{alias.name}"
                        target = submodule if submodule in MODULES else origin
                        edges.append(Edge(module, target, child.lineno, in_function, False, type_only))
                elif in_function and origin != "__future__":
                    third_party.append((child.lineno, origin))
            visit(child, inner, type_only or _is_type_checking(child))

    visit(tree, False, False)
    return edges, third_party


def _graph() -> tuple[list[Edge], dict[str, list[tuple[int, str]]]]:
    edges: list[Edge] = []
    deferred: dict[str, list[tuple[int, str]]] = {}
    for module, path in MODULES.items():
        found, third_party = _imports(module, path)
        edges += found
        if third_party:
            deferred[module] = third_party
    return edges, deferred


EDGES, DEFERRED_THIRD_PARTY = _graph()


def _cycles(edges: list[Edge]) -> list[list[str]]:
    """The strongly connected components with more than one module (or a module importing itself)."""
    graph: dict[str, set[str]] = {module: set() for module in MODULES}
    for edge in edges:
        if edge.target in graph:
            graph[edge.source].add(edge.target)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []
    counter = 0

    def connect(node: str) -> None:  # Tarjan's algorithm
        nonlocal counter
        index[node] = low[node] = counter
        counter += 1
        stack.append(node)
        on_stack.add(node)
        for successor in sorted(graph[node]):
            if successor not in index:
                connect(successor)
                low[node] = min(low[node], low[successor])
            elif successor in on_stack:
                low[node] = min(low[node], index[successor])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1 or node in graph[node]:
                components.append(sorted(component))

    for module in sorted(graph):
        if module not in index:
            connect(module)
    return components


def test_the_graph_sees_every_module_and_its_imports():
    # a guard against a parser that silently finds nothing
    assert {"soppi_gym", "soppi_gym.core.task", "soppi_gym.agents.base", "soppi_gym.envs"} <= set(MODULES)
    targets = {edge.target for edge in EDGES if edge.source == "soppi_gym.agents.base"}
    assert "soppi_gym.core.task" in targets and "soppi_gym.envs" in targets
    assert layer("soppi_gym.core.task") == 0 and layer("soppi_gym.envs") == 2 and layer("soppi_gym.demo") == ENTRY


def test_no_import_cycles():
    cycles = _cycles(EDGES)
    assert not cycles, "import cycles (move the shared code down a layer): " + "; ".join(
        " <-> ".join(component) for component in cycles
    )


def test_no_import_from_a_higher_layer():
    upward = [
        f"{edge.source}:{edge.line} ({LAYER_NAMES[layer(edge.source)]}) imports {edge.target} "
        f"({LAYER_NAMES[layer(edge.target)]})"
        for edge in EDGES
        if layer(edge.target) > layer(edge.source) and not edge.bare_root
    ]
    assert not upward, "imports from a higher layer:\n" + "\n".join(upward)


def test_no_function_level_imports_of_the_package():
    hidden = [f"{edge.source}:{edge.line} imports {edge.target}" for edge in EDGES if edge.in_function]
    assert not hidden, "imports inside functions hide the graph's edges; import at module level:\n" + "\n".join(hidden)


@pytest.mark.parametrize("module", sorted(DEFERRED_THIRD_PARTY) or [None])
def test_function_level_third_party_imports_say_why(module):
    if module is None:
        return
    lines = MODULES[module].read_text(encoding="utf-8").splitlines()
    silent = [
        f"{module}:{line} imports {name}"
        for line, name in DEFERRED_THIRD_PARTY[module]
        if "#" not in lines[line - 1] and (line < 2 or "#" not in lines[line - 2])
    ]
    assert not silent, "a third-party import inside a function needs a comment saying why:\n" + "\n".join(silent)


def test_the_checks_catch_a_cycle_and_an_upward_import():
    # the detector itself: a core module importing envs is both a cycle (envs imports core) and an upward edge
    up = Edge("soppi_gym.core.types", "soppi_gym.envs", 1, False, False, False)
    down = Edge("soppi_gym.envs", "soppi_gym.core.types", 1, False, False, False)
    assert _cycles([up, down]) == [["soppi_gym.core.types", "soppi_gym.envs"]]
    assert _cycles([dataclasses.replace(up, type_only=True), down])  # a cycle in annotations counts too
    assert layer(up.target) > layer(up.source)
