"""What a Python source file of the project imports, read from its syntax tree (no import runs)."""

from __future__ import annotations

import ast
from pathlib import Path


def module_name(path: Path, root: Path) -> str:
    """``frame.adjustment.solver`` of ``root/frame/adjustment/solver.py`` (a package's ``__init__``: the package)."""
    parts = list(Path(path).relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def source_module(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    """The absolute name of the module ``from ... import`` reads, in ``module`` (a package when ``is_package``)."""
    if not node.level:
        return node.module or ""
    package = module.split(".") if is_package else module.split(".")[:-1]
    base = package[: len(package) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def is_module(name: str, root: Path) -> bool:
    """Whether ``name`` is a module or package of the tree at ``root``."""
    path = Path(root).joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()
