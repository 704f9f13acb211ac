"""The package's layout: every module has a layer, and imports only downwards (docs/CONTRIBUTING.md).

Imports are read from the code, module level and inside functions alike. Three rules:

* every module of ``blurlib`` is in :data:`LAYERS` (a new module must be given its place);
* a module imports only modules of a lower layer, or of its own layer inside its own
  subpackage; and no import circle among the package's modules;
* a submodule never imports from its own package's face (``from . import name`` where the
  name is not a submodule): the face re-exports, it is never a source.

The walls follow from the layers: the estimator and the online monitor never see the
simulation or the experiment (the ground truth); nothing below ``plotting`` draws and
nothing but ``__main__`` imports the command line.
"""

import ast
from pathlib import Path

import blurlib

PKG = Path(blurlib.__file__).parent

# Layer of each module or subpackage (a subpackage's modules share its layer); lower first.
LAYERS = {
    "blurlib._checks": 0,         # argument checks every stage uses
    "blurlib._version": 0,
    "blurlib.io": 1,              # frames in (the image rule, folders, videos), files out (atomic)
    "blurlib.simulate": 2,        # the world: lenses, the camera, test patterns
    "blurlib.estimate": 2,        # a frame -> its blur (never sees the simulation)
    "blurlib.collision": 3,       # blur -> looming -> filters -> warning, the online monitor
    "blurlib.analysis": 4,        # the experiment's tables, calibration, the closed loop, studies
    "blurlib.teaching": 5,        # for people: the teaching explorer ...
    "blurlib.plotting": 6,        # ... the figures ...
    "blurlib.cli": 7,             # ... and the command line
    "blurlib.__main__": 8,
    "blurlib": 9,                 # the face re-exports from every layer below it
}
# Inside a subpackage its modules import each other; the order (left imports nothing to its
# right) is checked by the circle test.


def _modules() -> dict[str, Path]:
    out = {}
    for p in sorted(PKG.rglob("*.py")):
        parts = list(p.relative_to(PKG.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


MODULES = _modules()


def _unit(module: str) -> str:
    """The key of LAYERS a module belongs to (its subpackage at the first level, or itself)."""
    parts = module.split(".")
    return ".".join(parts[:2]) if len(parts) >= 2 else module


def _imports(module: str) -> list[tuple[str, list[str], int]]:
    """``(target module, names, line)`` of every blurlib import in a module, anywhere in it."""
    path = MODULES[module]
    here = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[: len(here) - (node.level - 1)] + ([node.module] if node.module else [])
                target = ".".join(base)
            else:
                target = node.module or ""
            if target == "blurlib" or target.startswith("blurlib."):
                found.append((target, [a.name for a in node.names], node.lineno))
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("blurlib"):
                    found.append((a.name, [], node.lineno))
    return found


def _depends(module: str) -> set[str]:
    """The package's modules a module depends on (``from pkg import sub`` depends on ``sub``)."""
    deps = set()
    for target, names, _ in _imports(module):
        subs = [f"{target}.{n}" for n in names if f"{target}.{n}" in MODULES]
        deps.update(subs)
        if len(subs) < len(names) or not names:
            t = target
            while t not in MODULES:
                t = t.rsplit(".", 1)[0]
            deps.add(t)
    deps.discard(module)
    return deps


def test_every_module_has_a_layer():
    missing = [m for m in MODULES if _unit(m) not in LAYERS]
    assert not missing, f"modules without a layer in tests/test_layout.py: {missing}"


def test_imports_go_only_downwards():
    bad = []
    for module in MODULES:
        mine = LAYERS[_unit(module)]
        for dep in _depends(module):
            if _unit(dep) == _unit(module):
                continue  # inside its own subpackage: the circle test orders these
            theirs = LAYERS[_unit(dep)]
            if theirs >= mine:
                bad.append(f"{module} (layer {mine}) imports {dep} (layer {theirs})")
    assert not bad, "imports against the one-way flow:\n" + "\n".join(bad)


def test_no_import_circle():
    graph = {m: _depends(m) for m in MODULES}
    # package faces import their submodules and nothing imports a face back (next test), so
    # a circle through a face is one through its submodules: leave faces out of the walk
    faces = {m for m, p in MODULES.items() if p.name == "__init__.py"}
    state, circles = {}, []

    def visit(m, stack):
        state[m] = 1
        stack.append(m)
        for d in sorted(graph[m] - faces):
            if state.get(d) == 1:
                circles.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d, stack)
        stack.pop()
        state[m] = 2

    for m in sorted(set(graph) - faces):
        if m not in state:
            visit(m, [])
    assert not circles, "import circles: " + "; ".join(" -> ".join(c) for c in circles)


def test_no_submodule_imports_from_its_package_face():
    bad = []
    for module in MODULES:
        for target, names, line in _imports(module):
            face = MODULES.get(target)
            if face is None or face.name != "__init__.py" or module == target:
                continue
            if not (module + ".").startswith(target + "."):
                continue  # another package's face: a user's view, allowed from above
            names_from_face = [n for n in names if f"{target}.{n}" not in MODULES]
            if names_from_face:
                bad.append(f"{module}:{line} imports {names_from_face} from its package's face {target}")
    assert not bad, "\n".join(bad)


def test_the_walls_hold():
    # what the layers imply, said once more in words: the estimator and the monitor never
    # see the simulation or the experiment; nothing in the library draws or parses a command line
    for module in MODULES:
        deps = {_unit(d) for d in _depends(module)}
        if _unit(module) in ("blurlib.estimate", "blurlib.collision"):
            assert not deps & {"blurlib.simulate", "blurlib.analysis"}, module
        if LAYERS[_unit(module)] < LAYERS["blurlib.plotting"]:
            assert not deps & {"blurlib.plotting", "blurlib.cli"}, module
