"""The direction of imports (DESIGN.md, docs/architecture.md): ``frame`` never imports ``pushbroom``,
the frame core no frame model, and no library module the command line."""

import ast
import pkgutil
import subprocess
import sys
from pathlib import Path

import frame
from helpers.python_imports import is_module, module_name, source_module

FRAME_DIR = Path(frame.__file__).parent


def test_no_frame_source_file_mentions_a_pushbroom_import():
    offenders = []
    for path in FRAME_DIR.rglob("*.py"):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            offenders += [f"{path}:{node.lineno}" for n in names if n.split(".")[0] == "pushbroom"]
    assert offenders == []


def test_importing_every_frame_module_loads_no_pushbroom_module():
    modules = [m.name for m in pkgutil.walk_packages(frame.__path__, "frame.")]
    code = "import sys\n" + "".join(f"import {m}\n" for m in modules) + (
        "bad = [m for m in sys.modules if m == 'pushbroom' or m.startswith('pushbroom.')]\n"
        "print(bad)\nsys.exit(1 if bad else 0)\n"
    )
    completed = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert completed.returncode == 0, completed.stdout + completed.stderr


ROOT = FRAME_DIR.parent
#: The frame core (docs/architecture.md): the least-squares core, native code, rotations, errors.
FRAME_CORE = ("frame.adjustment", "frame.native", "frame.rotation", "frame.errors")


def _imported_modules(path: Path) -> list:
    """(line, absolute module name) of every import in ``path``, relative imports resolved; for
    ``from x import y`` also ``x.y`` when that is a module."""
    module = module_name(path, ROOT)
    found = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            source = source_module(node, module, path.name == "__init__.py")
            found.append((node.lineno, source))
            found += [(node.lineno, f"{source}.{alias.name}") for alias in node.names
                      if is_module(f"{source}.{alias.name}", ROOT)]
    return found


def _within(module: str, packages) -> bool:
    return any(module == p or module.startswith(p + ".") for p in packages)


def test_the_frame_core_imports_no_other_frame_module():
    """frame.adjustment, frame.native, frame.rotation and frame.errors know nothing of cameras or blocks."""
    offenders = []
    for path in sorted(FRAME_DIR.rglob("*.py")):
        if not _within(module_name(path, ROOT), FRAME_CORE):
            continue
        offenders += [f"{path.relative_to(ROOT)}:{line}: {name}" for line, name in _imported_modules(path)
                      if _within(name, ("frame",)) and name != "frame" and not _within(name, FRAME_CORE)]
    assert offenders == []


def test_only_the_command_line_imports_the_command_line():
    """pushbroom.cli and pushbroom.commands wire library calls together; no library module needs them."""
    import pushbroom

    offenders = []
    for top in (FRAME_DIR, Path(pushbroom.__file__).parent):
        for path in sorted(top.rglob("*.py")):
            if _within(module_name(path, ROOT), ("pushbroom.cli", "pushbroom.commands")):
                continue
            offenders += [f"{path.relative_to(ROOT)}:{line}: {name}" for line, name in _imported_modules(path)
                          if _within(name, ("pushbroom.cli", "pushbroom.commands"))]
    assert offenders == []


def test_the_scans_see_relative_and_nested_imports():
    """The scans themselves, on imports known to be there: a lazy relative import inside a function
    (frame/rotation.py) and ``from .. import native`` (frame/adjustment/codegen.py)."""
    rotation = [name for _, name in _imported_modules(FRAME_DIR / "rotation.py")]
    assert "frame.adjustment.codegen" in rotation
    codegen = [name for _, name in _imported_modules(FRAME_DIR / "adjustment" / "codegen.py")]
    assert "frame.native" in codegen
    assert not _within("frame.collinearity", FRAME_CORE) and _within("frame.adjustment.solver", FRAME_CORE)
