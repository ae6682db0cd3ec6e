"""The kernels built into the package: found by key, for the CPU this process runs on.

``pip install .`` (``setup.py``) builds the units of :mod:`.catalogue` (the library's own
residual kinds and the hand-written kernels at the block sizes its models use) into one shared
library per instruction-set level, ``frame/native/_builtin_<level>`` (an extension module of the
package, called through ctypes like the libraries built at run time):

- on x86-64 ``x86_64_v2`` (SSE4.2, POPCNT: every x86-64 CPU of the last fifteen years) and
  ``x86_64_v3`` (AVX2, FMA, BMI2), the wider one chosen at load time when the CPU has it
  (:func:`cpu_supports`, asked of the baseline library); elsewhere one ``generic`` library;
- every level built without floating-point contraction (``-ffp-contract=off``), so that the
  numbers are the same on every CPU and equal to those of the numpy twins where those are
  written operation for operation;
- a unit's entry point ``symbol`` is exported as ``pb_<key>_<symbol>``, the key
  (:func:`builtin_key`) a hash of what the unit's text is a function of (its text, or the
  CasADi Function's serialisation, the generator's options and the batch loop) and of its
  compile-time constants; so a kind finds its built-in code by the same identity that keys the
  run-time cache, without generating C, and a unit whose equation changed is not found (and is
  built at run time instead).

The library is looked for beside this module, then in the installed distribution (a source
tree run beside an installed copy, as the test suite is, uses the installed library): safe
because a unit is taken only under the key of its exact code.

``PUSHBROOM_BUILTIN_TARGET`` (``x86-64-v2``, ``x86-64-v3``, ``generic``) picks a level instead of
the CPU's best; ``none`` switches the built-in library off (the run-time build and fallbacks only).
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib.machinery
import json
import os
import platform
import threading
from pathlib import Path

from . import threads

__all__ = ["BUILTIN_FORMAT", "TARGET_VARIABLE", "builtin_key", "cpu_supports", "exported_name", "levels", "lookup",
           "module_name", "reset", "status"]

#: Version of the key layout of the built-in library.
BUILTIN_FORMAT = 1
#: The environment variable that forces a level (or ``none``).
TARGET_VARIABLE = "PUSHBROOM_BUILTIN_TARGET"


def levels(machine: str | None = None) -> list:
    """The instruction-set levels built for ``machine`` (default: this one), the most portable first."""
    machine = (machine or platform.machine()).lower()
    if machine in ("x86_64", "amd64", "x64"):
        return ["x86-64-v2", "x86-64-v3"]
    return ["generic"]


def module_name(level: str) -> str:
    """The extension module of ``level``: ``_builtin_x86_64_v3``."""
    return "_builtin_" + level.replace("-", "_")


def builtin_key(unit) -> str:
    """24 hex digits of the SHA-256 of what ``unit``'s code is (source identity and constants).

    Not the compiler, the flags or the CPU: the package's build fixes those for each level.
    """
    description = {"format": BUILTIN_FORMAT, "source": unit.source_digest(),
                   "defines": [[str(name), str(value)] for name, value in unit.defines]}
    canonical = json.dumps(description, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()[:24]


def exported_name(unit, symbol: str) -> str:
    """The name under which the built-in library exports ``symbol`` of ``unit``."""
    return f"pb_{builtin_key(unit)}_{symbol}"


_lock = threading.Lock()
_state: dict = {}


#: The distribution whose installed copy may hold the library (see the module docstring).
DISTRIBUTION = "pushbroom-orientation"


def _folders() -> list:
    folders = [Path(__file__).parent]
    try:
        from importlib import metadata

        # Every copy, not the first found: a source tree's own build metadata (the egg-info a
        # non-editable ``pip install .`` leaves in it) is found first when it is the working folder.
        for distribution in metadata.distributions(name=DISTRIBUTION):
            installed = Path(distribution.locate_file("frame/native"))
            if installed.is_dir() and all(installed.resolve() != f.resolve() for f in folders):
                folders.append(installed)
    except Exception:  # noqa: BLE001 - not installed, or metadata unreadable: the folders found so far
        pass
    return folders


def _library_file(level: str) -> Path | None:
    folders = _state.get("folders")
    if folders is None:
        folders = _state["folders"] = _folders()
    for folder in folders:
        for suffix in importlib.machinery.EXTENSION_SUFFIXES:
            path = folder / (module_name(level) + suffix)
            if path.is_file():
                return path
    return None


def cpu_supports(level: str, library) -> bool:
    """True when this CPU (and its operating system) runs code of ``level``; asked of a loaded built-in library."""
    if level in ("x86-64-v2", "generic"):
        return True
    probe = getattr(library, "pb_builtin_cpu_supports_" + level.replace("-", "_"), None)
    if probe is None:
        return False
    probe.argtypes, probe.restype = [], ctypes.c_int
    return bool(probe())


def _load() -> dict:
    """Load the built-in library of the chosen level once per process: {"library", "level", "path", "reason"}."""
    state = _state.get("loaded")
    if state is not None:
        return state
    with _lock:
        state = _state.get("loaded")
        if state is None:
            state = _choose()
            _state["loaded"] = state
    return state


def _choose() -> dict:
    forced = os.environ.get(TARGET_VARIABLE, "").strip()
    built = [level for level in levels() if _library_file(level) is not None]
    if forced.lower() == "none":
        return {"library": None, "level": None, "path": None, "reason": f"{TARGET_VARIABLE}=none"}
    if forced and forced not in built:
        return {"library": None, "level": None, "path": None,
                "reason": f"{TARGET_VARIABLE}={forced!r}, but the built-in levels are {built or 'none'}"}
    if not built:
        return {"library": None, "level": None, "path": None,
                "reason": "the package was installed without its built-in kernels"}
    threads.prefer_passive_waiting()
    try:
        baseline = ctypes.CDLL(str(_library_file(built[0])))
    except OSError as exc:
        return {"library": None, "level": None, "path": None, "reason": f"loading the built-in kernels failed: {exc}"}
    level = forced or built[0]
    if not forced:
        for candidate in built[1:]:
            if cpu_supports(candidate, baseline):
                level = candidate
    library = baseline
    if level != built[0]:
        try:
            library = ctypes.CDLL(str(_library_file(level)))
        except OSError:  # keep the baseline
            level = built[0]
    return {"library": library, "level": level, "path": str(_library_file(level)), "reason": None}


def lookup(unit, symbol: str):
    """The built-in ctypes function ``symbol`` of ``unit`` (argument types not yet set), or None."""
    library = _load()["library"]
    if library is None:
        return None
    try:
        return getattr(library, exported_name(unit, symbol))
    except AttributeError:
        return None


def status() -> dict:
    """Which built-in library this process uses: ``level``, ``path``, and ``reason`` when none."""
    state = _load()
    return {"level": state["level"], "path": state["path"], "reason": state["reason"],
            "levels": [level for level in levels() if _library_file(level) is not None]}


def reset() -> None:
    """Choose the level again on next use (tests; libraries already loaded stay mapped)."""
    with _lock:
        _state.clear()
