"""No module of the project uses another module's private names (issue 14).

A name with a leading underscore is the business of its module: what another module needs is
a public building block (documented, in ``__all__``) or lives in the module that owns the job.
An AST scan of ``frame``, ``pushbroom``, ``examples`` and ``benchmarks`` (like
tests/test_import_direction.py for the direction of imports) refuses

- ``from frame.x import _name`` (absolute or relative) of a project module, and
- ``module._name`` where ``module`` was bound by an import of a project module
  (``from frame.adjustment import normal_equations as ne; ne._pairs``).

Dunder names (``__version__``) are not private.  Tests may still reach into a module to check or
replace its internals; they are not scanned.
"""

from __future__ import annotations

import ast
from pathlib import Path

import frame
from helpers.python_imports import is_module, module_name, source_module

ROOT = Path(frame.__file__).resolve().parent.parent
SCANNED = ("frame", "pushbroom", "examples", "benchmarks")
PROJECT_PACKAGES = ("frame", "pushbroom")


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _is_project_module(name: str, root: Path) -> bool:
    return name.split(".")[0] in PROJECT_PACKAGES and is_module(name, root)


def private_uses(source: str, module: str, is_package: bool = False, root: Path = ROOT) -> list:
    """(line, text) of every use of another project module's private name in ``source``."""
    tree = ast.parse(source)
    found = []
    modules = {}  # local name -> project module it is bound to
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            source = source_module(node, module, is_package)
            if source.split(".")[0] not in PROJECT_PACKAGES:
                continue
            for alias in node.names:
                if _private(alias.name) and source != module:
                    found.append((node.lineno, f"from {source} import {alias.name}"))
                full = f"{source}.{alias.name}"
                if _is_project_module(full, root):
                    modules[alias.asname or alias.name] = full
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] not in PROJECT_PACKAGES:
                    continue
                if alias.asname:  # import frame.adjustment.solver as solver
                    modules[alias.asname] = alias.name
                else:  # import frame.adjustment.solver binds frame
                    modules[alias.name.split(".")[0]] = alias.name.split(".")[0]
    for node in ast.walk(tree):
        if not isinstance(node, ast.Attribute):
            continue
        chain, value = [node.attr], node.value
        while isinstance(value, ast.Attribute):
            chain.append(value.attr)
            value = value.value
        if not isinstance(value, ast.Name) or value.id not in modules:
            continue
        # frame.adjustment._x or ne._x: the private part follows a chain of module names only.
        target = modules[value.id]
        for part in reversed(chain):
            if _private(part):
                if target != module:
                    found.append((node.lineno, f"{target}.{part}"))
                break
            if not _is_project_module(f"{target}.{part}", root):
                break
            target = f"{target}.{part}"
    return sorted(set(found))


def test_no_module_uses_a_private_name_of_another_module():
    offenders = []
    for top in SCANNED:
        for path in sorted((ROOT / top).rglob("*.py")):
            module = module_name(path, ROOT)
            for line, text in private_uses(path.read_text(), module, path.name == "__init__.py"):
                offenders.append(f"{path.relative_to(ROOT)}:{line}: {text}")
    assert offenders == [], "private names used across modules:\n" + "\n".join(offenders)


def test_the_scan_finds_each_kind_of_private_use():
    """The scan itself: every kind of cross-module private use is found, public and own names are not."""
    source = (
        "from frame.collinearity import project_to_focal_plane, _hidden\n"
        "from .normal_equations import _pairs\n"
        "from ..rotation import rotation_matrix\n"
        "from . import normal_equations as ne\n"
        "import frame.adjustment.solver\n"
        "import numpy as np\n"
        "from frame.bundle import __doc__\n"
        "ne._pairs(1)\n"
        "ne.public(2)\n"
        "frame.adjustment.solver._step()\n"
        "np._NoValue\n"
    )
    found = private_uses(source, "frame.adjustment.covariance")
    assert sorted(text for _, text in found) == [
        "frame.adjustment.normal_equations._pairs",
        "frame.adjustment.solver._step",
        "from frame.adjustment.normal_equations import _pairs",
        "from frame.collinearity import _hidden",
    ]
    # A module's own private names are its business.
    assert private_uses("from .covariance import _own\n", "frame.adjustment.covariance") == []
