"""The C compiler, the one set of flags every kernel is built with, and what they resolve to.

Every library built at run time (the kinds and kernel sizes that are not built into the package,
:mod:`.builtin`) is built by :func:`compile_command`: one compiler (the first of ``$CC``, ``cc``,
``gcc``, ``clang`` found on the PATH), the flags of :data:`BASE_FLAGS` and :data:`TARGET_FLAGS`,
:data:`OPENMP_FLAGS` when the compiler builds and links OpenMP code (probed once per process:
the kernels' threads, ``frame/native/src/parallel.h``), and ``-ffp-contract=off`` for kernels
that must round like their numpy twins operation for operation (no fused multiply-add).

The cache key must name what the code was built *for*, not just what it was built *from*: with
``-march=native`` the same source and flags give different machine code on different CPUs.  So
:func:`describe` asks the compiler what it would run for :data:`TARGET_FLAGS` (``cc -### ...``,
whose compile job lists the resolved ``-march=`` and every ``-m`` option for GCC, or the
``-target-cpu`` and ``-target-feature`` list for Clang) and records that, with the compiler's
version and target triple; only when the compiler cannot say does it fall back to the CPU model
and flags of ``/proc/cpuinfo``.  One probe per compiler and process (about 10 ms).
"""

from __future__ import annotations

import os
import platform
import shlex
import shutil
import struct
import subprocess
import sys
import tempfile
import threading
from dataclasses import dataclass

__all__ = ["BASE_FLAGS", "EXACT_ROUNDING_FLAGS", "LINK_LIBRARIES", "OPENMP_FLAGS", "TARGET_FLAGS", "Toolchain",
           "compile_command", "describe", "find_compiler"]

#: Optimisation and shared-library flags of every build.
BASE_FLAGS = ("-O3", "-fPIC", "-shared")
#: The instruction set the code is built for (resolved by :func:`describe` for the cache key).
TARGET_FLAGS = ("-march=native",)
#: Added for kernels that reproduce numpy's rounding operation for operation.
EXACT_ROUNDING_FLAGS = ("-ffp-contract=off",)
#: Linked into every library (the generated code and the kernels call libm).
LINK_LIBRARIES = ("-lm",)
#: Compile and link flags of the kernels' threads, where the compiler supports them.
OPENMP_FLAGS = ("-fopenmp",)

#: Options of Clang's compile job that name the target (each followed by its value).
_CLANG_TARGET_OPTIONS = ("-target-cpu", "-target-feature", "-triple", "-tune-cpu")


@dataclass(frozen=True)
class Toolchain:
    """A C compiler and what it builds for.

    Attributes
    ----------
    compiler : str
        Absolute path of the compiler executable.
    identity : tuple of str
        Its version banner and target triple (e.g. ``gcc version 12.2.0 ...``, ``Target: x86_64-linux-gnu``).
    target : tuple of str
        What :data:`TARGET_FLAGS` resolve to on this machine (``-march=znver3 -mavx2 ...``), or
        the CPU's model and flags when the compiler cannot say.
    openmp : bool
        The compiler builds and links :data:`OPENMP_FLAGS` (then every library is built with them).
    """

    compiler: str
    identity: tuple
    target: tuple
    openmp: bool = False

    def description(self) -> dict:
        """Everything about the toolchain that goes into a cache key (JSON-serialisable)."""
        return {
            "compiler": self.compiler,
            "identity": list(self.identity),
            "target": list(self.target),
            "platform": [sys.platform, platform.machine(), f"{8 * _pointer_size()}-bit"],
        }


def _pointer_size() -> int:
    return struct.calcsize("P")


def find_compiler() -> str | None:
    """Absolute path of the C compiler: ``$CC``, else ``cc``, ``gcc`` or ``clang``; None if none is found."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name:
            path = shutil.which(name)
            if path:
                return path
    return None


def compile_command(compiler: str, source: str, output: str, defines=(), exact_rounding: bool = False,
                    openmp: bool = False) -> list:
    """The one compiler command line of the package (a list for :func:`subprocess.run`).

    Parameters
    ----------
    compiler : str
    source, output : str
        The C file and the shared library to write.
    defines : sequence of (name, value)
        Compile-time constants, passed as ``-Dname=value``.
    exact_rounding : bool
        Add :data:`EXACT_ROUNDING_FLAGS`.
    openmp : bool
        Add :data:`OPENMP_FLAGS` (compile and link).
    """
    return [compiler, *flags(defines, exact_rounding, openmp), "-o", output, source, *LINK_LIBRARIES]


def flags(defines=(), exact_rounding: bool = False, openmp: bool = False) -> list:
    """Every flag of a build, in command-line order (what the cache key records)."""
    return [*BASE_FLAGS, *TARGET_FLAGS, *(EXACT_ROUNDING_FLAGS if exact_rounding else ()),
            *(OPENMP_FLAGS if openmp else ()), *(f"-D{name}={value}" for name, value in defines)]


_lock = threading.Lock()
_described: dict = {}


def describe(compiler: str) -> Toolchain:
    """The :class:`Toolchain` of ``compiler`` (probed once per process and compiler)."""
    toolchain = _described.get(compiler)
    if toolchain is None:
        with _lock:
            toolchain = _described.get(compiler)
            if toolchain is None:
                toolchain = _probe(compiler)
                _described[compiler] = toolchain
    return toolchain


def _probe(compiler: str) -> Toolchain:
    """Run ``compiler -### TARGET_FLAGS -x c -c /dev/null`` and read its identity and resolved target."""
    try:
        shown = subprocess.run(
            [compiler, "-###", *TARGET_FLAGS, "-x", "c", "-c", os.devnull, "-o", os.devnull],
            capture_output=True, text=True, timeout=60,
        )
        text = shown.stderr + shown.stdout
    except (OSError, subprocess.SubprocessError):
        text = ""
    identity = tuple(line.strip() for line in text.splitlines()
                     if " version " in line or line.startswith("Target:"))
    if not identity:
        identity = (_version_banner(compiler),)
    target = _resolved_target(text) or _cpu_description()
    return Toolchain(compiler=os.path.realpath(compiler), identity=identity, target=target,
                     openmp=_builds_openmp(compiler))


_OPENMP_PROBE = "#include <omp.h>\nint main(void) { return omp_get_max_threads() > 0 ? 0 : 1; }\n"


def _builds_openmp(compiler: str) -> bool:
    """True when ``compiler`` compiles and links a program with :data:`OPENMP_FLAGS` (about 50 ms)."""
    with tempfile.TemporaryDirectory(prefix="pushbroom-openmp-") as scratch:
        try:
            shown = subprocess.run([compiler, *OPENMP_FLAGS, "-x", "c", "-", "-o", os.path.join(scratch, "probe")],
                                   input=_OPENMP_PROBE, capture_output=True, text=True, timeout=60)
        except (OSError, subprocess.SubprocessError):
            return False
    return shown.returncode == 0


def _resolved_target(text: str) -> tuple:
    """The target options of the compile job that ``-###`` printed (empty when there is none).

    GCC's ``cc1`` job: every ``-m`` option (``-march=znver3``, ``-mavx2``, ``-mno-avx512f`` ...)
    and the ``--param`` cache sizes; Clang's ``-cc1`` job: ``-triple``, ``-target-cpu``,
    ``-tune-cpu`` and every ``-target-feature``.
    """
    for line in text.splitlines():
        try:
            tokens = shlex.split(line)
        except ValueError:
            continue
        clang = "-cc1" in tokens
        if not tokens or not (clang or os.path.basename(tokens[0]) == "cc1"):
            continue
        with_value = _CLANG_TARGET_OPTIONS if clang else ("--param",)
        target, keep_next = [], False
        for token in tokens[1:]:
            if keep_next:
                target.append(token)
                keep_next = False
            elif token in with_value:
                target.append(token)
                keep_next = True
            elif not clang and token.startswith("-m"):
                target.append(token)
        return tuple(target)
    return ()


def _version_banner(compiler: str) -> str:
    try:
        shown = subprocess.run([compiler, "--version"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.SubprocessError):
        return "unknown compiler"
    lines = (shown.stdout or shown.stderr).strip().splitlines()
    return lines[0] if lines else "unknown compiler"


def _cpu_description() -> tuple:
    """The CPU model and instruction-set flags (Linux ``/proc/cpuinfo``), else the platform's processor."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as handle:
            fields = {}
            for line in handle:
                if not line.strip():
                    break  # the first processor is enough
                key, _, value = line.partition(":")
                fields[key.strip()] = value.strip()
        keep = [f"{key}: {fields[key]}" for key in ("vendor_id", "model name", "flags", "Features", "CPU part")
                if key in fields]
        if keep:
            return ("cpuinfo", *keep)
    except OSError:
        pass
    return ("processor", platform.machine(), platform.processor())
