"""geql's imports obey the design's layering (DESIGN.md, CONTRIBUTING.md): read from the source.

Every module under ``src/geql`` is parsed (``ast``, nothing imported) and its imports of geql
modules collected, at module level and hidden ones (inside a function, or under
``if TYPE_CHECKING:``), with relative imports resolved and ``from geql import x`` read as the
submodule ``geql.x`` when there is one. Three rules follow:

1. no import of a geql module inside a function: a cycle or an upward arrow hidden so is still
   one, and a module's dependencies belong in its first lines;
2. no import cycle among geql modules, function-level imports included. An import under
   ``if TYPE_CHECKING:`` stands at the top and never runs, so it cannot make one: it is how a
   module of a package names, for its annotations, a class of the same package that imports it
   (``agents/model_file.py`` and ``agents/base.py``);
3. arrows point down only, ``TYPE_CHECKING`` imports included: a module imports modules of lower
   layers (:data:`LAYERS`) or of its own top-level package, never a higher layer nor a sibling
   of its own layer.

Imports by name at run time (the registry's ``"module:attribute"`` entry points, Gymnasium's
env entry points) are not imports here: they are how lower layers name higher ones on purpose.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

SOURCE = Path(__file__).resolve().parents[1] / "src" / "geql"

# The layers, top down, each a set of geql's top-level modules and packages (``geql`` is the
# package's own ``__init__``). A module may import any module of a layer below its own, and
# modules of its own top-level package (without a cycle); never a layer above, nor another
# member of its own layer, which stays independent of it.
LAYERS: tuple[tuple[str, ...], ...] = (
    # ``python -m geql``.
    ("__main__",),
    # Every subcommand: the only layer that prints and exits.
    ("cli",),
    # Hyperparameter search (``geql tune``): drives experiments' backends and agents by name.
    ("tuning",),
    # Specs, runner, backends, store, stats, plots, report: drive agents by name, never reach
    # inside one.
    ("experiments",),
    # The package's facade (``geql/__init__.py``): re-exports make_agent, load, Agent and the
    # helpers users call, and holds ``__version__``.
    ("geql",),
    # make_agent / load (look up by name, validate, build), and the training callbacks, which
    # evaluate and save an agent from outside its loop.
    ("api", "callbacks"),
    # The agents (the one learning loop and its variants), and the fitted visual system (a
    # visual featurizer and IAUU's state collapser) an agent can be built on.
    ("agents", "visual_system"),
    # What a Q-learning agent is made of: Q-functions and explorers; and the assembly of an
    # agent from registered names (make_agent's and Agent.load's), which reaches the
    # components through their registry entry points, never by import.
    ("approximators", "exploration", "assembly"),
    # Independent of each other and of everything above: the boosted trees' public fit API and
    # kernels, the environments (Gymnasium), the paper's vision pipeline.
    ("trees", "envs", "vision"),
    # Helpers shared by several layers: step-size and epsilon schedules, policy rollouts, the
    # featurizer base class and default featurizers; the declared hyperparameters described
    # under each preset (geql presets, the reference page).
    ("schedules", "evaluation", "featurizers", "reference"),
    # The preset tables, looked up through the registry.
    ("presets",),
    # Leaves over the errors: parameter declaration and validation, atomic file writes, the
    # registry of component names, the TensorBoard event writer.
    ("config", "atomic", "registry", "tensorboard_log"),
    # Leaves importing no geql module: the error types, transition batches and TD targets,
    # numba's cache folder (set before anything imports numba).
    ("errors", "transitions", "_numba_cache"),
)

# geql modules that may be imported inside a function because they wrap an optional heavy
# dependency (torch, SB3, Ray, Optuna, tensorboard) at their top. The wrappers themselves
# (agents/sb3.py, experiments/backends.py, tensorboard_log.py) import the heavy package inside
# their own functions, so importing the wrapper costs nothing; agents/sb3_networks.py defines
# torch and SB3 subclasses (MinAtar's network, a DQN), which need the packages at class
# definition, so agents/sb3.py imports it inside its functions.
LOCAL_IMPORT_ALLOWED: frozenset[str] = frozenset({"geql.agents.sb3_networks"})


@dataclass(frozen=True)
class Import:
    """One import of a geql module: who imports what, where, and whether it is hidden."""

    importer: str
    imported: str
    line: int
    where: str  # "module", "function" or "type-checking"

    @property
    def edge(self) -> tuple[str, str]:
        return (self.importer, self.imported)

    def __str__(self) -> str:
        hidden = "" if self.where == "module" else f" ({self.where})"
        return f"{module_path(self.importer)}:{self.line}: {self.imported}{hidden}"


def module_names(source: Path = SOURCE) -> dict[str, Path]:
    """Every module under ``source`` by dotted name (a package by its own name)."""
    names = {}
    for path in sorted(source.rglob("*.py")):
        parts = (source.name, *path.relative_to(source).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        names[".".join(parts)] = path
    return names


MODULES = module_names()


def module_path(name: str) -> str:
    """``src/geql/...py`` of a module, for messages."""
    return str(MODULES[name].relative_to(SOURCE.parent.parent)) if name in MODULES else name


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def imports_of(
    name: str, text: str, is_package: bool, known: Iterable[str], root: str = "geql"
) -> list[Import]:
    """The imports of ``root``'s modules in one module's source ``text``.

    A relative import resolves against ``name`` (a package's own name for an ``__init__``);
    ``from a import b`` imports ``a.b`` when that is one of the ``known`` modules, else ``a``.
    """
    known = set(known)
    package = name.split(".") if is_package else name.split(".")[:-1]
    found: list[Import] = []

    def add(target: str, node: ast.stmt, where: str) -> None:
        record = Import(name, target, node.lineno, where)
        if target.split(".")[0] == root and target != name and record not in found:
            found.append(record)

    def visit(node: ast.AST, where: str) -> None:
        for child in ast.iter_child_nodes(node):
            inner = where
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
                inner = "function"
            elif isinstance(child, ast.If) and _is_type_checking(child.test) and where == "module":
                # Only the body is type-checking; an ``else:`` branch runs.
                for statement in child.body:
                    visit(ast.Module(body=[statement], type_ignores=[]), "type-checking")
                for statement in child.orelse:
                    visit(ast.Module(body=[statement], type_ignores=[]), where)
                continue
            if isinstance(child, ast.Import):
                for alias in child.names:
                    add(alias.name, child, where)
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package[: len(package) - (child.level - 1)]
                    module = ".".join([*base, child.module] if child.module else base)
                else:
                    module = child.module or ""
                for alias in child.names:
                    submodule = f"{module}.{alias.name}"
                    add(submodule if submodule in known else module, child, where)
            visit(child, inner)

    visit(ast.parse(text), "module")
    return found


def all_imports() -> list[Import]:
    """The geql imports of every geql module."""
    found = []
    for name, path in MODULES.items():
        is_package = path.name == "__init__.py"
        found += imports_of(name, path.read_text(encoding="utf-8"), is_package, MODULES)
    return found


IMPORTS = all_imports()


def unit(name: str) -> str:
    """The top-level module or package a module belongs to (``geql`` for the facade)."""
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


LAYER_OF = {member: depth for depth, layer in enumerate(LAYERS) for member in layer}


def find_cycles(edges: Iterable[tuple[str, str]]) -> list[list[str]]:
    """One cycle (``[a, b, ..., a]``) per strongly connected group of modules (Tarjan)."""
    graph: dict[str, set[str]] = {}
    for a, b in edges:
        graph.setdefault(a, set()).add(b)
        graph.setdefault(b, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[set[str]] = []

    def connect(node: str) -> None:  # recursion depth: the modules in one chain, a few dozen
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph[node]):
            if nxt not in index:
                connect(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            group = set()
            while True:
                member = stack.pop()
                on_stack.discard(member)
                group.add(member)
                if member == node:
                    break
            if len(group) > 1:
                groups.append(group)

    for node in sorted(graph):
        if node not in index:
            connect(node)
    return [_cycle_in(graph, group) for group in groups]


def _cycle_in(graph: dict[str, set[str]], group: set[str]) -> list[str]:
    """A shortest cycle through the group's first module (breadth first, inside the group)."""
    start = min(group)
    came_from = {start: start}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for nxt in sorted(graph[node] & group):
                if nxt == start:
                    path = [node]
                    while path[-1] != start:
                        path.append(came_from[path[-1]])
                    return [*reversed(path), start]
                if nxt not in came_from:
                    came_from[nxt] = node
                    following.append(nxt)
        frontier = following
    raise AssertionError(f"no cycle in the strongly connected group {sorted(group)}")


def _hidden(imports: Iterable[Import]) -> list[Import]:
    return [i for i in imports if i.where == "function" and i.imported not in LOCAL_IMPORT_ALLOWED]


def _upward(imports: Iterable[Import]) -> list[Import]:
    return [
        i
        for i in imports
        if unit(i.importer) != unit(i.imported)
        and LAYER_OF[unit(i.importer)] >= LAYER_OF[unit(i.imported)]  # LAYERS is top down
    ]


def _describe(cycle: list[str], imports: Iterable[Import]) -> str:
    where = {i.edge: i for i in imports}
    steps = [str(where[(a, b)]) for a, b in zip(cycle, cycle[1:], strict=False)]
    return " -> ".join(cycle) + "\n    " + "\n    ".join(steps)


def test_every_top_level_module_has_a_layer() -> None:
    units = {unit(name) for name in MODULES}
    assert not units - LAYER_OF.keys(), f"give these a layer in LAYERS: {units - LAYER_OF.keys()}"
    assert not LAYER_OF.keys() - units, (
        f"LAYERS names modules that are gone: {LAYER_OF.keys() - units}"
    )
    assert len(LAYER_OF) == sum(map(len, LAYERS)), "a module is in two layers"


def test_every_geql_import_is_at_module_level() -> None:
    hidden = _hidden(IMPORTS)
    assert not hidden, (
        "import these at the top of the module; if that makes a cycle, move what both sides "
        "need into a lower module:\n" + "\n".join(map(str, hidden))
    )


def test_no_import_cycle() -> None:
    imports = [i for i in IMPORTS if i.where != "type-checking"]
    cycles = find_cycles(i.edge for i in imports)
    assert not cycles, "import cycles:\n" + "\n".join(_describe(c, imports) for c in cycles)


def test_imports_point_down_the_layers() -> None:
    upward = _upward(IMPORTS)
    lines = [f"{i}: {unit(i.importer)} may not import {unit(i.imported)}" for i in upward]
    assert not upward, "imports against the layers (see LAYERS):\n" + "\n".join(lines)


# -- the reader itself, on small sources ------------------------------------------------------
KNOWN = ("geql", "geql.a", "geql.a.b", "geql.a.c", "geql.d")


def test_relative_and_submodule_imports_resolve() -> None:
    text = (
        "from . import c\n"
        "from .b import thing\n"
        "from .. import d\n"
        "from geql import a, __version__\n"
        "import geql.d\n"
        "import numpy\n"
    )
    found = imports_of("geql.a.b", text, False, KNOWN)
    assert [(i.imported, i.where) for i in found] == [
        ("geql.a.c", "module"),
        ("geql.d", "module"),
        ("geql.a", "module"),
        ("geql", "module"),
        ("geql.d", "module"),
    ]
    # In a package's __init__, "." is the package itself.
    assert [i.imported for i in imports_of("geql.a", "from . import b\n", True, KNOWN)] == [
        "geql.a.b"
    ]


def test_hidden_imports_are_told_apart() -> None:
    text = (
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n"
        "    from geql.a import b\n"
        "else:\n"
        "    import geql.d\n"
        "def f():\n"
        "    from geql import d\n"
        "class K:\n"
        "    import geql.a.c\n"
        "    def m(self):\n"
        "        import geql.a\n"
    )
    found = imports_of("geql.x", text, False, KNOWN)
    assert [(i.imported, i.where, i.line) for i in found] == [
        ("geql.a.b", "type-checking", 3),
        ("geql.d", "module", 5),
        ("geql.d", "function", 7),
        ("geql.a.c", "module", 9),
        ("geql.a", "function", 11),
    ]


def test_cycles_are_found_and_spelled_out() -> None:
    edges = [("a", "b"), ("b", "c"), ("c", "a"), ("c", "d"), ("d", "e"), ("e", "d")]
    assert sorted(find_cycles(edges)) == [["a", "b", "c", "a"], ["d", "e", "d"]]
    assert find_cycles([("a", "b"), ("b", "c"), ("a", "c")]) == []
