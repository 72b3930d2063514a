"""The shape of ``cosim/``, read from its import graph (docs/architecture.md).

The layers: engine <- car <- runs <- studies <- cli, with build, validation and figures beside
them. Each package may import only the packages its row of `MAY_IMPORT` names (and itself,
and ``cosim.errors``); there is no import circle between modules, not even through an import
inside a function; no module uses a private name (``_x``) of another; no module is longer
than 800 lines; ``cosim/`` has at most 10 entries. docs/architecture.md draws the package
graph, and the test below holds the drawing to the code.

The graph is read here with :mod:`ast`, independently of the code under test.
"""
import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
COSIM = ROOT / "cosim"

#: What each package may import besides itself and cosim.errors (the issue's layer rule).
MAY_IMPORT = {
    "errors": set(),
    "engine": set(),
    "car": {"engine"},
    "runs": {"engine", "car"},
    "build": {"engine", "car"},
    "validation": {"engine"},
    "figures": {"engine", "car"},
    "studies": {"engine", "car", "runs", "build", "validation", "figures"},
    "cli": {"engine", "car", "runs", "studies", "build", "validation", "figures"},
}


def _modules() -> dict:
    """Dotted name -> path of every module of cosim."""
    out = {}
    for path in sorted(COSIM.rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path):
    """(imported module, imported name or None, line) for every import of a cosim module,
    at any depth of the code (an import inside a function counts)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "cosim":
                    yield alias.name, None, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            if module.split(".")[0] != "cosim":
                continue
            for alias in node.names:
                full = f"{module}.{alias.name}"
                if full in MODULES or (COSIM.parent / (full.replace(".", "/") + ".c")).exists():
                    yield full, None, node.lineno  # a module, imported from its package
                else:
                    yield module, alias.name, node.lineno


def _package(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _entry_point(name: str) -> bool:
    """``cosim`` itself (the public face) and ``__main__`` modules may import any layer."""
    return name == "cosim" or name.endswith(".__main__")


def test_each_package_imports_only_the_layers_below_it():
    wrong = []
    for name, path in MODULES.items():
        if _entry_point(name):
            continue
        own = _package(name)
        for module, _, line in _imports(name, path):
            other = _package(module)
            if other in ("", own, "errors") or other in MAY_IMPORT[own]:
                continue
            wrong.append(f"{path.relative_to(ROOT)}:{line} imports {module}")
    assert wrong == []


def _module_graph() -> dict:
    graph = {name: set() for name in MODULES}
    for name, path in MODULES.items():
        for module, _, _ in _imports(name, path):
            target = module if module in MODULES else None
            if target and target != name:
                graph[name].add(target)
    return graph


def _cycles(graph: dict) -> list:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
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
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_no_import_circle_between_modules():
    graph = _module_graph()
    # a package's __init__ that re-exports its modules is not a circle with them: the
    # modules must not import their package's face
    for name in MODULES:
        if MODULES[name].name == "__init__.py":
            graph[name] = {m for m in graph[name] if not m.startswith(name + ".")}
    assert _cycles(graph) == []


def test_a_circle_is_found():
    """The circle search itself finds one (a -> b -> c -> a)."""
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_private_name_is_used_outside_its_module():
    wrong = []
    for name, path in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        aliases = {}
        for module, imported, line in _imports(name, path):
            if imported is not None and imported.startswith("_"):
                wrong.append(f"{path.relative_to(ROOT)}:{line} imports {module}.{imported}")
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and \
                    node.module.startswith("cosim"):
                for alias in node.names:
                    if f"{node.module}.{alias.name}" in MODULES:
                        aliases[alias.asname or alias.name] = f"{node.module}.{alias.name}"
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.startswith("cosim") and alias.asname:
                        aliases[alias.asname] = alias.name
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) \
                    and node.value.id in aliases and node.attr.startswith("_") \
                    and not node.attr.startswith("__"):
                wrong.append(f"{path.relative_to(ROOT)}:{node.lineno} uses "
                             f"{aliases[node.value.id]}.{node.attr}")
    assert wrong == []


def test_no_module_is_longer_than_800_lines():
    long = {str(p.relative_to(ROOT)): n for p in MODULES.values()
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > 800}
    assert long == {}


def test_cosim_has_at_most_ten_entries():
    """Modules and packages at the top of cosim/ (py.typed, the PEP 561 marker, is data)."""
    entries = sorted(p.name for p in COSIM.iterdir()
                     if p.name not in ("__pycache__", "py.typed"))
    assert len(entries) <= 10, entries


def _drawn_edges() -> set:
    """The package graph drawn in docs/architecture.md (the mermaid block)."""
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    block = re.search(r"```mermaid\n(.*?)```", text, re.S)
    assert block, "docs/architecture.md has no mermaid block"
    return set(re.findall(r"^\s*(\w+)\s*-->\s*(\w+)\s*$", block.group(1), re.M))


def test_the_drawing_in_docs_architecture_is_the_import_graph():
    """An arrow A --> B for every package A that imports package B (errors left out: every
    package may import it), and no other arrow."""
    edges = set()
    for name, path in MODULES.items():
        if _entry_point(name):
            continue
        own = _package(name)
        for module, _, _ in _imports(name, path):
            other = _package(module)
            if other not in ("", own, "errors") and own != "errors":
                edges.add((own, other))
    assert _drawn_edges() == edges


@pytest.mark.parametrize("package", sorted(p for p in MAY_IMPORT if p != "errors"))
def test_each_package_opens_with_a_table_of_its_modules(package):
    """The package's docstring names each of its modules (its one reason to change)."""
    init = COSIM / package / "__init__.py"
    doc = ast.get_docstring(ast.parse(init.read_text(encoding="utf-8"))) or ""
    modules = sorted(p.stem for p in (COSIM / package).iterdir()
                     if (p.suffix == ".py" and not p.name.startswith("__"))
                     or (p.is_dir() and (p / "__init__.py").exists()))
    missing = [m for m in modules if f"``{m}``" not in doc and f"``{m}/``" not in doc]
    assert missing == []
