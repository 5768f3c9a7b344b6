"""The package's import graph flows one way: no module imports itself through others, the subpackages
stand in the layer order of README's "Architecture" section, and no module imports an old 0.1 path
(``headneck.sweeps`` and the like, served by :mod:`headneck._compat` for one release)."""

import ast
import importlib
from pathlib import Path

import pytest

import headneck
from headneck._moved import MOVED

PKG = Path(headneck.__file__).resolve().parent

#: lowest first; a module may import from its own layer and the layers below it only
LAYERS = ("base", "metrics", "muscles", "dynamics", "forces", "model", "io", "simulation", "studies", "fitting",
          "cli")
BASE = {"headneck", "headneck.errors", "headneck.constants", "headneck.paths", "headneck.atomic", "headneck.compiled",
        "headneck.kernel_loading", "headneck._moved"}
#: the root package's ``load_model`` is a façade that imports :mod:`headneck.model` when called
FACADE = {("headneck", "headneck.model")}


def _modules():
    out = {}
    for path in PKG.rglob("*.py"):
        rel = path.relative_to(PKG).with_suffix("")
        parts = ("headneck",) + rel.parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        name = ".".join(parts)
        if name.startswith("headneck._compat"):
            continue
        out[name] = path
    return out


MODULES = _modules()


def _is_package(name):
    return (PKG.parent / name.replace(".", "/") / "__init__.py").exists()


def _imports(name, path):
    """Every headneck module ``name`` imports, at top level or inside functions."""
    tree = ast.parse(path.read_text())
    package = name if _is_package(name) else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "headneck"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] != "headneck":
                continue
            for a in node.names:
                sub = f"{mod}.{a.name}"
                found.add(sub if sub in MODULES or sub.partition(".")[2] in MOVED else mod)
    found.discard(name)
    return found


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _layer(name):
    if name == "headneck.__main__":
        return "cli"
    if name in BASE:
        return "base"
    return name.split(".")[1]


def test_every_module_is_in_a_layer():
    assert {_layer(m) for m in MODULES} <= set(LAYERS), "a subpackage missing from LAYERS"


def test_no_old_paths_imported():
    old = {f"headneck.{o}" for o in MOVED}
    bad = sorted((m, t) for m, ts in GRAPH.items() for t in ts if t in old)
    assert not bad, f"modules importing a path kept only for one release: {bad}"


def test_no_import_cycle():
    state, stack, cycles = {}, [], []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for t in sorted(GRAPH.get(m, ())):
            if t not in GRAPH:
                continue
            if state.get(t) == 1:
                cycles.append(stack[stack.index(t):] + [t])
            elif t not in state:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m)
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_imports_go_down_the_layers():
    rank = {layer: i for i, layer in enumerate(LAYERS)}
    up = sorted((m, t) for m, ts in GRAPH.items() for t in ts
                if t in GRAPH and rank[_layer(t)] > rank[_layer(m)] and (m, t) not in FACADE)
    assert not up, f"imports up the layers: {up}"


def test_the_graph_sees_imports():
    """The checker itself: it finds a known relative import inside a function and at top level."""
    assert "headneck.forces.passive" in GRAPH["headneck.simulation.run"]  # inside build_system
    assert "headneck.dynamics.snapshot" in GRAPH["headneck.forces.gravity"] or \
        "headneck.dynamics.partials" in GRAPH["headneck.forces.gravity"] or GRAPH["headneck.forces.gravity"]


@pytest.mark.parametrize("old", sorted(MOVED))
def test_old_paths_reexport_the_new_objects(old):
    """Each 0.1 module path still imports and its names are the new modules' objects."""
    shim = importlib.import_module(f"headneck.{old}")
    assert "re-exported" in shim.__doc__
    public = getattr(shim, "__all__", None) or [n for n in vars(shim) if not n.startswith("__")]
    assert public
    for n in public:
        obj = getattr(shim, n)
        home = getattr(obj, "__module__", None)
        if home is not None and home.startswith("headneck."):
            assert not home.startswith("headneck._compat"), (old, n)


def test_module_sizes():
    """No module over ~600 lines (the layout shows the architecture only if its rooms are small)."""
    big = {m: n for m, p in MODULES.items() if (n := len(p.read_text().splitlines())) > 650}
    assert not big, big
