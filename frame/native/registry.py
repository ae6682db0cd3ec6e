"""Load each native library once per process, and the one fallback policy when it cannot be had.

:func:`function` returns a ready ctypes function of a :class:`.build.BuildUnit` (built into the
cache or found there, loaded once, shared by every thread); it raises
:class:`NativeCodeUnavailable` with the reason when

- ``PUSHBROOM_NO_CODEGEN`` is set (any non-empty value; read on every call, so it also holds for
  libraries this process loaded before it was set),
- no C compiler is found, or
- the build or the load failed (remembered: a failed unit is not retried in this process).

Callers with a slower twin (numpy, the CasADi virtual machine) use :func:`function_or_none` or
call :func:`report_fallback` themselves: the first fallback of a process prints one note on
stderr saying that the slow path is used and why; later ones are silent.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import subprocess
import sys
import threading

from . import build, builtin, threads, toolchain

__all__ = ["NativeCodeUnavailable", "compiler_available", "disabled_reason", "failure", "function",
           "function_or_none", "load_kernel", "recording", "report_fallback", "reset"]


class NativeCodeUnavailable(RuntimeError):
    """Compiled code cannot be used; the message says why."""


_lock = threading.Lock()
_unit_locks: dict = {}
_libraries: dict = {}  # BuildUnit key -> ctypes.CDLL
_functions: dict = {}  # (BuildUnit key, symbol) -> configured ctypes function
_failures: dict = {}  # BuildUnit key -> reason
_failures_by_stem: dict = {}
_state = {"toolchain": None, "probed": False, "reported": False}
_recorders: list = []  # lists that receive every (unit, symbol) asked for (frame.native.catalogue)


def disabled_reason() -> str | None:
    """Why compiled code is switched off by the environment (``PUSHBROOM_NO_CODEGEN``), or None."""
    if os.environ.get("PUSHBROOM_NO_CODEGEN"):
        return "PUSHBROOM_NO_CODEGEN is set"
    return None


def _toolchain() -> toolchain.Toolchain:
    """The process's toolchain (chosen and probed on first use); raises when there is no compiler."""
    if not _state["probed"]:
        with _lock:
            if not _state["probed"]:
                compiler = toolchain.find_compiler()
                _state["toolchain"] = None if compiler is None else toolchain.describe(compiler)
                _state["probed"] = True
    if _state["toolchain"] is None:
        raise NativeCodeUnavailable("no C compiler found (looked for $CC, cc, gcc and clang on the PATH) for "
                                    "code that is not built into the package")
    return _state["toolchain"]


def compiler_available() -> bool:
    """True when a C compiler is found and ``PUSHBROOM_NO_CODEGEN`` is not set."""
    if disabled_reason() is not None:
        return False
    try:
        _toolchain()
    except NativeCodeUnavailable:
        return False
    return True


def _unit_key(unit: build.BuildUnit) -> tuple:
    # The identity (or the text, whose hash Python caches) stands for the source: two units
    # built from equal text share one library.
    source = unit.identity if unit.identity is not None else unit.source
    return unit.stem, source, tuple(unit.defines), bool(unit.exact_rounding)


def _library(unit: build.BuildUnit) -> ctypes.CDLL:
    reason = disabled_reason()
    if reason is not None:
        raise NativeCodeUnavailable(reason)
    key = _unit_key(unit)
    handle = _libraries.get(key)
    if handle is not None:
        return handle
    with _lock:
        unit_lock = _unit_locks.setdefault(key, threading.Lock())
    with unit_lock:  # one build per unit; other units build in parallel
        handle = _libraries.get(key)
        if handle is not None:
            return handle
        if key in _failures:
            raise NativeCodeUnavailable(_failures[key])
        try:
            handle = _build_and_load(unit, _toolchain())
        except NativeCodeUnavailable as exc:
            _failures[key] = _failures_by_stem[unit.stem] = str(exc)
            raise
        _libraries[key] = handle
        return handle


def _build_and_load(unit, tools) -> ctypes.CDLL:
    threads.prefer_passive_waiting()
    try:
        path = build.build(unit, tools)
        try:
            return ctypes.CDLL(str(path))
        except OSError:
            # A damaged entry (e.g. truncated by a full disk): rebuild it once.
            build.discard(path)
            return ctypes.CDLL(str(build.build(unit, tools)))
    except subprocess.CalledProcessError as exc:
        output = (exc.stderr or exc.stdout or "").strip().splitlines()
        detail = "; ".join(output[:3]) + (" ..." if len(output) > 3 else "")
        raise NativeCodeUnavailable(f"compiling {unit.stem} failed ({detail or f'exit status {exc.returncode}'})") from exc
    except OSError as exc:
        raise NativeCodeUnavailable(f"building or loading {unit.stem} in {build.cache_directory()} failed: {exc}") from exc


@contextlib.contextmanager
def recording():
    """Collect the ``(unit, symbol)`` pairs asked of :func:`function` within the block (:mod:`.catalogue`)."""
    asked: list = []
    _recorders.append(asked)
    try:
        yield asked
    finally:
        _recorders.remove(asked)


def function(unit: build.BuildUnit, symbol: str, argtypes, restype=ctypes.c_int):
    """The ctypes function ``symbol`` of ``unit``'s library, with its argument and result types set.

    Raises
    ------
    NativeCodeUnavailable
        With the reason (see the module docstring).
    """
    for recorder in _recorders:
        recorder.append((unit, symbol))
    key = (_unit_key(unit), symbol)
    entry = _functions.get(key)
    if entry is not None and disabled_reason() is None:
        return entry
    reason = disabled_reason()
    if reason is not None:
        raise NativeCodeUnavailable(reason)
    entry = builtin.lookup(unit, symbol)
    if entry is None:
        handle = _library(unit)
        try:
            entry = getattr(handle, symbol)
        except AttributeError as exc:
            raise NativeCodeUnavailable(f"{unit.stem} has no function {symbol!r}") from exc
    entry.argtypes = list(argtypes)
    entry.restype = restype
    _functions[key] = entry
    return entry


def function_or_none(unit: build.BuildUnit, symbol: str, argtypes, restype=ctypes.c_int):
    """Like :func:`function`, but None (after the once-per-process note) when compiled code cannot be had."""
    try:
        return function(unit, symbol, argtypes, restype)
    except NativeCodeUnavailable as exc:
        report_fallback(str(exc))
        return None


def report_fallback(reason: str) -> None:
    """Say on stderr, once per process, that the slow fallback is used and why."""
    with _lock:
        if _state["reported"]:
            return
        _state["reported"] = True
    print(
        f"pushbroom-orientation: compiled kernels are not used ({reason}); running the slower numpy and "
        "CasADi virtual-machine forms instead (same equations; shown once per process)",
        file=sys.stderr,
    )


def failure(stem: str) -> str | None:
    """Why the unit called ``stem`` could not be built or loaded in this process (None if it could, or was not tried)."""
    return _failures_by_stem.get(stem)


def load_kernel(source: str, stem: str, symbol: str, argtypes, restype=None, origin: str | None = None):
    """The ctypes function ``symbol`` of C ``source`` (built on first use), or None when it cannot be had.

    For kernels that must round like their numpy twin: built without floating-point contraction.
    ``source`` is the complete C text, ``stem`` names the cached file, ``argtypes`` and
    ``restype`` are set on the returned function.  ``origin``: the C file of the package that
    ``source`` is the text of (relative to the package's root, ``pushbroom/linesensor/x.c``), so
    that the package's build can build it in (:mod:`.catalogue`).  None when
    ``PUSHBROOM_NO_CODEGEN`` is set, or the kernel is not built in and there is no compiler or
    the build failed (the reason is in :func:`failure`, and printed once per process); the
    caller then runs its numpy form.
    """
    unit = build.BuildUnit(stem, source, exact_rounding=True, recipe=("file", origin) if origin else ())
    return function_or_none(unit, symbol, argtypes, restype)


def reset() -> None:
    """Forget the loaded libraries, failures, the chosen compiler and the note (a fresh process, for tests).

    Libraries already loaded stay mapped; functions obtained before remain usable.
    """
    with _lock:
        _libraries.clear()
        _functions.clear()
        _failures.clear()
        _failures_by_stem.clear()
        _unit_locks.clear()
        _state.update(toolchain=None, probed=False, reported=False)
    builtin.reset()
