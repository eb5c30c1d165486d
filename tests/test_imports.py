"""The package's structure: imports run one way, and nothing private of a dependency is used.

The import graph is read from the source with `ast` (every `import`, at module level or
inside a function, except under `if TYPE_CHECKING:`, which only type checkers run), so
the test sees a cycle that lazy imports would hide at run time. A fresh interpreter then
checks what `import jaxtether` and the command line's start-up load.
"""

import ast
import pathlib
import subprocess
import sys

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parent.parent / "jaxtether"
# Dependencies whose private names (a leading underscore) must not be used: they move
# between versions (equinox moved its error-mode switch, hence the old `<0.14` pin).
DEPENDENCIES = {"equinox", "diffrax", "jax", "jaxlib", "optax", "optimistix", "lineax"}


def _module_name(path: pathlib.Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(tree: ast.AST):
    """Every Import / ImportFrom node outside `if TYPE_CHECKING:` blocks."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and _is_type_checking(node):
            stack.extend(node.orelse)
            continue
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        stack.extend(ast.iter_child_nodes(node))


def _modules() -> dict[str, tuple[pathlib.Path, ast.AST]]:
    return {
        _module_name(path): (path, ast.parse(path.read_text(), str(path)))
        for path in sorted(PACKAGE.rglob("*.py"))
    }


def _graph(modules) -> dict[str, set[str]]:
    """Module -> the package's modules it imports."""
    graph = {name: set() for name in modules}
    for name, (path, tree) in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in _imports(tree):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            else:
                if node.level:
                    base = package.split(".")
                    base = base[: len(base) - node.level + 1]
                    source = ".".join(base + ([node.module] if node.module else []))
                else:
                    source = node.module or ""
                # `from X import y`: the module X.y if there is one, else X itself.
                targets = [
                    f"{source}.{alias.name}" if f"{source}.{alias.name}" in modules else source
                    for alias in node.names
                ]
            for target in targets:
                if target in modules and target != name:
                    graph[name].add(target)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, on_stack, stack, components = {}, {}, set(), [], []

    def visit(node):
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in sorted(graph[node]):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return components


def test_the_package_has_no_import_cycle():
    modules = _modules()
    graph = _graph(modules)
    # The reader sees the package's edges (else the test could pass on an empty graph).
    assert "jaxtether.result" in graph["jaxtether.simulate"]
    assert "jaxtether.runtime" in graph["jaxtether.cli"]
    assert _cycles(graph) == []


def test_the_checker_finds_a_cycle():
    # The cycle finder itself, on the shape of the cycles this package used to have.
    graph = {"cli": {"command"}, "command": {"cli"}, "io": {"result"}, "result": set()}
    assert _cycles(graph) == [["cli", "command"]]


def _private_uses(tree: ast.AST) -> list[str]:
    """`import dep._x`, `from dep._x import ...`, `from dep import _x` and `dep.a._x`."""
    found = []
    aliases = set()
    for node in _imports(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                root, *rest = alias.name.split(".")
                if root in DEPENDENCIES:
                    aliases.add(alias.asname or root)
                    if any(part.startswith("_") for part in rest):
                        found.append(f"import {alias.name}")
        elif node.module and not node.level:
            root, *rest = node.module.split(".")
            if root in DEPENDENCIES:
                private_names = [a.name for a in node.names if a.name.startswith("_")]
                if any(part.startswith("_") for part in rest) or private_names:
                    found.append(f"from {node.module} import {private_names or '...'}")
                aliases.update(alias.asname or alias.name for alias in node.names)
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_"):
            if node.attr.startswith("__") and node.attr.endswith("__"):
                continue
            root = node.value
            while isinstance(root, ast.Attribute):
                root = root.value
            if isinstance(root, ast.Name) and root.id in aliases:
                found.append(f"{ast.unparse(node)}")
    return found


def test_no_private_name_of_a_dependency_is_used():
    offenders = {
        str(path.relative_to(PACKAGE.parent)): uses
        for path, tree in _modules().values()
        if (uses := _private_uses(tree))
    }
    assert offenders == {}


def test_the_private_use_checker_finds_the_old_uses():
    # What the package did before (jaxtether/cli.py, montecarlo/runner.py).
    source = (
        "import equinox._errors\n"
        "import diffrax\n"
        "names = diffrax.RESULTS._name_to_item\n"
        "from jax._src import core\n"
    )
    assert len(_private_uses(ast.parse(source))) == 3


def _loaded_after(statement: str) -> set[str]:
    code = f"import sys\n{statement}\nprint(' '.join(sorted(sys.modules)))"
    output = subprocess.run(
        [sys.executable, "-c", code], check=True, capture_output=True, text=True
    ).stdout
    return set(output.split())


HEAVY = {"pandas", "optax", "xarray", "pyarrow", "dask", "distributed", "matplotlib", "scipy"}


@pytest.mark.parametrize(
    "statement",
    ["import jaxtether", "import jaxtether.cli; jaxtether.cli.main  # the entry point"],
)
def test_start_up_imports_nothing_heavy(statement):
    loaded = _loaded_after(statement)
    roots = {name.split(".")[0] for name in loaded}
    # Not even equinox: the command line must set EQX_ON_ERROR before it is imported.
    assert roots.isdisjoint(HEAVY | {"equinox", "diffrax"}), roots & (HEAVY | {"equinox"})
    assert "jaxtether.montecarlo.runner" not in loaded
    assert "jaxtether.montecarlo.command" in loaded or statement == "import jaxtether"


def test_lazy_names_resolve():
    import jaxtether as jt

    # The function, not the module of the same name, once the module is imported too.
    import jaxtether.simulate  # noqa: F401

    assert callable(jt.simulate) and jt.simulate.__module__ == "jaxtether.simulate"
    assert jt.SimulationResult.__module__ == "jaxtether.result"
    assert jt.montecarlo.MonteCarloConfig.__name__ == "MonteCarloConfig"
    with pytest.raises(AttributeError, match="no attribute 'simulat'"):
        jt.simulat  # noqa: B018
