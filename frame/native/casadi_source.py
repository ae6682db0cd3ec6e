"""The C of a CasADi Function's batch kernel: CasADi's generated code and the batch loop.

One generator serves the run-time build (:mod:`frame.adjustment.codegen`) and the package's
build (``setup.py``, from the serialised Functions of :mod:`.catalogue`), so that a kind built
into the package and one built at run time are the same code under the same key.

A kernel is a function of its Function's serialisation, the generator's options and the batch
loop (``frame/native/src/casadi_batch.c``): :func:`identity` is that text, the kernel's name is
derived from it (``k`` + 24 hex digits), and its entry point is ``<name>_batch``.  The CasADi
version is not part of the identity: the same serialisation is the same sequence of operations,
whichever version writes it out as C.
"""

from __future__ import annotations

import hashlib
import re

from .build import BuildUnit, source_file

__all__ = ["GENERATOR_OPTIONS", "batch_unit", "generated_text", "identity", "kernel_name"]

#: Options of CasADi's code generator (part of every kernel's identity).
GENERATOR_OPTIONS = {"with_header": False, "casadi_int": "long long"}


def identity(serialised: str) -> str:
    """What the kernel of the Function serialised as ``serialised`` is a function of."""
    return "\n".join([serialised, repr(sorted(GENERATOR_OPTIONS.items())), source_file("casadi_batch.c")])


def kernel_name(serialised: str) -> str:
    """The generated function's C name: unique per identity, so that many kernels share a process or a library."""
    return "k" + hashlib.sha256(identity(serialised).encode()).hexdigest()[:24]


def generated_text(function, name: str) -> str:
    """CasADi's C for ``function`` renamed ``name``, followed by the batch loop."""
    import casadi as ca

    symbols = [function.sx_in(i) for i in range(function.n_in())]
    renamed = ca.Function(name, symbols, function.call(symbols))
    generator = ca.CodeGenerator(f"{name}.c", dict(GENERATOR_OPTIONS))
    generator.add(renamed)
    return generator.dump() + "\n" + source_file("casadi_batch.c")


def batch_unit(function, serialised: str | None = None) -> tuple:
    """The :class:`BuildUnit` of ``function``'s batch kernel and its entry point's name.

    ``serialised``: ``function.serialize()`` when the caller has it already.  The unit's source
    is generated only when it must be built; its identity finds a kernel built into the package
    or cached without generating the C again.
    """
    import casadi as ca

    serialised = function.serialize() if serialised is None else serialised
    name = kernel_name(serialised)
    defines = (
        ("BATCH_FUNCTION", name),
        ("BATCH_N_IN", function.n_in()),
        ("BATCH_N_OUT", function.n_out()),
        ("BATCH_OUT_ROWS", ",".join(str(function.size1_out(j)) for j in range(function.n_out()))),
        ("BATCH_OUT_COLS", ",".join(str(function.size2_out(j)) for j in range(function.n_out()))),
    )
    stem = "residual_" + re.sub(r"[^A-Za-z0-9_]", "_", function.name())[:40]
    unit = BuildUnit(stem, lambda: generated_text(function, name), defines=defines, identity=identity(serialised),
                     generator=f"casadi {ca.__version__}", recipe=("casadi", serialised))
    return unit, f"{name}_batch"
