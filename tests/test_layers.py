"""The package's structure, read from its source: four layers, ``core <- run <- experiments <- lessons``,
with the command line on top; no module imports a layer above its own, and no two modules import each
other, directly or round a longer circle. Every import counts, the ones inside functions too.

A failure names the module and the import that breaks the rule.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "ddpg_lib"
LAYERS = ("core", "run", "experiments", "lessons")
"""Bottom to top: a module may import its own layer and the ones before it."""
MAX_FUNCTION_LINES = 60  # long enough for a loop to read top to bottom in one function


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(path): path for path in sorted(PACKAGE.rglob("*.py"))}


def imported_modules(path: Path, known: set[str]) -> set[str]:
    """The ``ddpg_lib`` modules ``path`` imports, anywhere in the file: ``from ddpg_lib.x import y``
    counts ``ddpg_lib.x.y`` when that is a module, else ``ddpg_lib.x``."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names if alias.name.startswith("ddpg_lib")}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").startswith("ddpg_lib"):
            for alias in node.names:
                submodule = f"{node.module}.{alias.name}"
                found.add(submodule if submodule in known else node.module)
    return found & known


def layer_of(module: str) -> int | None:
    """The layer's rank (0 = core), or None for the package's front (``ddpg_lib``, ``ddpg_lib.__main__``)."""
    parts = module.split(".")
    return LAYERS.index(parts[1]) if len(parts) > 1 and parts[1] in LAYERS else None


def import_graph() -> dict[str, set[str]]:
    found = modules()
    return {name: imported_modules(path, set(found)) - {name} for name, path in found.items()}


def test_every_module_lives_in_a_layer_except_the_front():
    loose = [name for name in modules() if layer_of(name) is None]
    assert sorted(loose) == ["ddpg_lib", "ddpg_lib.__main__"]


@pytest.mark.parametrize("module", sorted(modules()))
def test_no_module_imports_a_layer_above_its_own(module):
    rank = layer_of(module)
    if rank is None:
        return  # the front: the package's re-exports and the command line may use every layer
    upward = sorted(other for other in import_graph()[module] if layer_of(other) is None or layer_of(other) > rank)
    assert not upward, f"{module} ({LAYERS[rank]}) imports {upward}"


def test_the_import_graph_has_no_circle():
    graph = import_graph()
    state: dict[str, str] = {}  # "open" while on the current path, "done" after

    def visit(module: str, path: list[str]) -> None:
        state[module] = "open"
        for other in sorted(graph[module]):
            if state.get(other) == "open":
                circle = path[path.index(other):] + [other]
                pytest.fail("import circle: " + " -> ".join(circle))
            if other not in state:
                visit(other, [*path, other])
        state[module] = "done"

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])


def test_the_rules_catch_an_upward_import_and_a_circle(tmp_path, monkeypatch):
    """The checks above can fail: a core module importing a lesson, and two modules importing each other."""
    package = tmp_path / "ddpg_lib"
    for layer in ("core", "lessons"):
        (package / layer).mkdir(parents=True)
        (package / layer / "__init__.py").write_text("")
    (package / "__init__.py").write_text("")
    (package / "core" / "a.py").write_text("def f():\n    from ddpg_lib.core.b import g\n")
    (package / "core" / "b.py").write_text("from ddpg_lib.core import a\nfrom ddpg_lib.lessons import c\n")
    (package / "lessons" / "c.py").write_text("")
    monkeypatch.setattr(f"{__name__}.PACKAGE", package)
    assert import_graph()["ddpg_lib.core.b"] == {"ddpg_lib.core.a", "ddpg_lib.lessons.c"}
    with pytest.raises(AssertionError, match="imports"):
        test_no_module_imports_a_layer_above_its_own("ddpg_lib.core.b")
    with pytest.raises(pytest.fail.Exception, match="ddpg_lib.core.a -> ddpg_lib.core.b -> ddpg_lib.core.a"):
        test_the_import_graph_has_no_circle()


def long_functions(path: Path) -> list[str]:
    return [f"{node.name} ({node.end_lineno - node.lineno + 1} lines, line {node.lineno})"
            for node in ast.walk(ast.parse(path.read_text()))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
            and node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES]


@pytest.mark.parametrize("module", sorted(modules()))
def test_no_function_is_longer_than_sixty_lines(module):
    """Short enough to read at a glance: docstring included, at most ``MAX_FUNCTION_LINES`` lines."""
    assert not long_functions(modules()[module]), f"{module}: {long_functions(modules()[module])}"


RUN_LEVEL_NAMES = ("TrainConfig", "eval_every", "eval_episodes", "checkpoint_every", "run_id")
"""What a run is made of: core's agent, buffers and algorithms neither import nor name it (a beta
schedule's horizon, ``total_steps``, is its own argument)."""


@pytest.mark.parametrize("module", [name for name in sorted(modules()) if layer_of(name) == 0])
def test_core_knows_nothing_about_runs(module):
    text = modules()[module].read_text()
    assert not [name for name in RUN_LEVEL_NAMES if name in text], module
