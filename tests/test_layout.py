"""The package's data flows one way: each module imports only the modules to its left.

``optics -> camera -> estimate -> looming -> filters -> datasets -> monitor -> experiment
-> calibrate -> report`` (docs/CONTRIBUTING.md); the estimator and the monitor never see the
camera or the experiment (the ground truth), and nothing in the library imports ``plotting``.
"""

import ast
from pathlib import Path

import blurlib

PKG = Path(blurlib.__file__).parent
# Modules (or subpackages) the walls forbid, per importer.
FORBIDDEN = {
    "estimate": {"camera", "experiment", "calibrate", "report", "plotting", "datasets", "avoidance", "cues"},
    "experiment": {"calibrate", "report", "plotting"},
    "calibrate": {"report", "plotting"},
    # the online monitor measures frames as a robot does: it never sees the ground truth
    "monitor": {"camera", "experiment", "calibrate", "report", "plotting", "avoidance", "cues"},
}


def _imports(path: Path) -> set[str]:
    """blurlib modules imported anywhere in a file (top level or inside functions)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            if node.level >= 1:  # relative: from .x import y, from . import x
                if mod:
                    found.add(mod.split(".")[0])
                else:
                    found.update(a.name for a in node.names)
            elif mod.startswith("blurlib."):
                found.add(mod.split(".")[1])
        elif isinstance(node, ast.Import):
            found.update(a.name.split(".")[1] for a in node.names if a.name.startswith("blurlib."))
    return found


def _files(module: str) -> list[Path]:
    sub = PKG / module
    return sorted(sub.glob("*.py")) if sub.is_dir() else [PKG / f"{module}.py"]


# The command line is a consumer at the end of the flow, like a notebook: it may draw.
CONSUMERS = {"plotting", "cli", "__main__"}


def test_no_library_module_imports_plotting():
    for path in PKG.rglob("*.py"):
        if path.stem not in CONSUMERS:
            assert "plotting" not in _imports(path), f"{path.relative_to(PKG)} imports plotting"


def test_nothing_in_the_library_imports_the_command_line():
    for path in PKG.rglob("*.py"):
        if path.stem not in CONSUMERS:
            assert "cli" not in _imports(path), f"{path.relative_to(PKG)} imports cli"


def test_walls_between_stages_hold():
    for module, forbidden in FORBIDDEN.items():
        for path in _files(module):
            bad = _imports(path) & forbidden
            assert not bad, f"{path.relative_to(PKG)} imports {sorted(bad)}, against the one-way data flow"
