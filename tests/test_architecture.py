"""The layout rules of docs/architecture.md, checked on the source text (no imports needed).

- Layers: errors, cache < model < solvers < analysis < fit < plots < cli. A module imports, at module
  level, only its own layer and the layers below it. The one exception is a function-level
  (lazy) import of `antherjax.plots` inside a result type's `.plot()` method, so that the core
  never imports matplotlib when it is imported.
- No import cycle between modules; the runtime package imports no SciPy; matplotlib is imported
  only under `antherjax/plots` (and by the CLI, which picks the backend).
- A name imported from another antherjax module has no leading underscore.
- No module is over 600 lines; the top-level `__init__` only re-exports.
"""

from __future__ import annotations

import ast
import pathlib

import pytest

SRC = pathlib.Path(__file__).resolve().parents[1] / "src" / "antherjax"
LAYERS = ["errors", "cache", "model", "solvers", "analysis", "fit", "plots", "cli"]
MAX_LINES = 600


def _module_name(path: pathlib.Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _layer(module: str) -> str:
    parts = module.split(".")
    return "init" if len(parts) == 1 else parts[1]


MODULES = {_module_name(p): p for p in sorted(SRC.rglob("*.py"))}


def _resolve(module: str, node: ast.ImportFrom, is_package: bool) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".")
    if not is_package:
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(module: str):
    """(target module, imported names, lineno, is_lazy, enclosing function name) per import."""
    path = MODULES[module]
    tree = ast.parse(path.read_text())
    is_package = path.name == "__init__.py"
    out = []

    def visit(node, func):
        for child in ast.iter_child_nodes(node):
            name = func
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                name = child.name
            if isinstance(child, ast.Import):
                for alias in child.names:
                    out.append((alias.name, [], child.lineno, func is not None, func))
            elif isinstance(child, ast.ImportFrom):
                target = _resolve(module, child, is_package)
                names = [a.name for a in child.names]
                out.append((target, names, child.lineno, func is not None, func))
            visit(child, name)

    visit(tree, None)
    return out


def _internal_target(target: str, names) -> list[str]:
    """The antherjax modules an import statement reaches (`from pkg import mod` → pkg.mod)."""
    if not target.startswith("antherjax"):
        return []
    hits = []
    for n in names or [""]:
        sub = f"{target}.{n}" if n else target
        hits.append(sub if sub in MODULES else target)
    return hits


def test_every_module_is_in_a_known_layer():
    unknown = [m for m in MODULES if _layer(m) not in LAYERS + ["init"]]
    assert not unknown, f"modules outside the layers {LAYERS}: {unknown}"


def test_lower_layers_never_import_higher_ones():
    bad = []
    for module in MODULES:
        own = _layer(module)
        if own == "init":
            continue
        for target, names, line, lazy, func in _imports(module):
            for t in _internal_target(target, names):
                layer = _layer(t)
                if layer == "init":
                    bad.append(f"{module}:{line} imports the top-level package")
                    continue
                if LAYERS.index(layer) <= LAYERS.index(own):
                    continue
                if lazy and layer == "plots" and func == "plot":
                    continue  # a result type's .plot() method (documented exception)
                bad.append(f"{module}:{line} ({own}) imports {t} ({layer})")
    assert not bad, "\n".join(bad)


def test_no_import_cycle():
    graph = {m: set() for m in MODULES}
    for module in MODULES:
        for target, names, _, lazy, _ in _imports(module):
            if lazy:
                continue
            for t in _internal_target(target, names):
                if t in MODULES and t != module:
                    graph[module].add(t)
    # A package's __init__ importing its own submodules is not a cycle of concern here.
    state, stack, cycles = {}, [], []

    def dfs(m):
        state[m] = 1
        stack.append(m)
        for n in graph[m]:
            if state.get(n) == 1:
                cycles.append(stack[stack.index(n):] + [n])
            elif n not in state:
                dfs(n)
        stack.pop()
        state[m] = 2

    for m in graph:
        if m not in state:
            dfs(m)
    assert not cycles, f"import cycles: {cycles}"


def test_runtime_package_imports_no_scipy_and_matplotlib_only_in_plots():
    bad = []
    for module in MODULES:
        for target, _, line, lazy, func in _imports(module):
            root = target.split(".")[0]
            if root == "scipy":
                bad.append(f"{module}:{line} imports scipy (a test-only dependency)")
            # The CLI, on top of everything, picks the non-interactive backend.
            if root == "matplotlib" and _layer(module) not in ("plots", "cli"):
                if not (lazy and func == "plot"):
                    bad.append(f"{module}:{line} imports matplotlib outside antherjax.plots")
    assert not bad, "\n".join(bad)


def test_no_private_name_crosses_a_module_boundary():
    bad = []
    for module in MODULES:
        for target, names, line, _, _ in _imports(module):
            if not target.startswith("antherjax") or target == module:
                continue
            for n in names:
                if n.startswith("_") and n != "__version__":
                    bad.append(f"{module}:{line} imports {target}.{n}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_module_is_short(module):
    n = len(MODULES[module].read_text().splitlines())
    assert n <= MAX_LINES, f"{module} has {n} lines (at most {MAX_LINES})"


def test_top_level_init_only_reexports():
    tree = ast.parse(MODULES["antherjax"].read_text())
    allowed = (ast.Import, ast.ImportFrom, ast.Assign, ast.Expr)
    stray = [type(node).__name__ for node in tree.body if not isinstance(node, allowed)]
    assert not stray, f"antherjax/__init__.py defines more than re-exports: {stray}"
    import_names = set()
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            import_names.update(a.asname or a.name for a in node.names)
    all_node = next(n for n in tree.body if isinstance(n, ast.Assign)
                    and any(getattr(t, "id", None) == "__all__" for t in n.targets))
    exported = {elt.value for elt in all_node.value.elts}
    assert exported <= import_names, f"__all__ names not imported: {exported - import_names}"
