"""Native code of the package: one build, one cache, one load-once registry, one fallback policy.

Every compiled kernel of the library goes through this package:

- the hand-written C kernels live in ``frame/native/src/*.c`` (package data), with their
  compile-time block sizes passed as ``-D`` flags; CasADi-generated residual code
  (:mod:`frame.adjustment.codegen`) is built the same way;
- :mod:`.toolchain` finds the compiler and holds the one set of flags (``-O3 -march=native``,
  ``-ffp-contract=off`` for kernels that round like numpy);
- :mod:`.build` compiles a :class:`BuildUnit` into :func:`cache_directory`
  (``$PUSHBROOM_CACHE_DIR``, else ``$XDG_CACHE_HOME/pushbroom-orientation``, else
  ``~/.cache/pushbroom-orientation``) under a key of the source, every flag, the compiler's
  identity and version, the resolved CPU target and the platform, so that a cache shared between
  machines (a network home) never hands one machine code built for another;
- :mod:`.registry` loads each library once per process (thread-safe) and, when compiled code
  cannot be had (``PUSHBROOM_NO_CODEGEN`` set, no compiler, a failed build), lets the caller run
  its numpy or CasADi-VM twin after one note on stderr per process.

For a kernel of another module, :func:`load_kernel` takes C source text and returns the ctypes
function, or None when the caller must use its numpy form::

    from frame.native import DBL, I64, PTR, load_kernel

    kernel = load_kernel(SOURCE, "my_kernel", "entry", [I64, PTR, PTR, DBL])
    if kernel is None:
        ...  # the numpy form
"""

from __future__ import annotations

import ctypes

from . import builtin, casadi_source, catalogue
from .build import BuildUnit, cache_directory, source_file, source_unit
from .registry import (
    NativeCodeUnavailable,
    compiler_available,
    disabled_reason,
    failure,
    function,
    function_or_none,
    load_kernel,
    report_fallback,
)
from .threads import available_cores, thread_count

__all__ = ["BuildUnit", "DBL", "I64", "INT", "NativeCodeUnavailable", "PTR", "available_cores", "cache_directory",
           "compiler_available", "disabled_reason", "failure", "function", "function_or_none", "load_kernel",
           "report_fallback", "source_file", "source_unit", "thread_count"]

#: ctypes argument types of the kernels: int64 counts and indices, pointers, doubles, C ints.
I64, PTR, DBL, INT = ctypes.c_longlong, ctypes.c_void_p, ctypes.c_double, ctypes.c_int
