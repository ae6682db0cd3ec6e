"""Bulk evaluation of a CasADi Function over many observations.

Calling a ``casadi.Function`` once per observation, or even its ``map`` with numpy arrays, costs
far more than the arithmetic (DESIGN.md: 284 ms for the BAL Dubrovnik-16 Jacobians through
``map``, 9 ms through generated C).  So the Function is turned into C, the batch loop of
``frame/native/src/casadi_batch.c`` is appended (:mod:`frame.native.casadi_source`), and the
library is found by :mod:`frame.native`: built into the package for the library's own kinds
(:mod:`frame.native.builtin`, under a key of the Function's serialisation), else built once at
run time and cached on disk (under a key of the serialisation, the flags, the compiler and the
CPU target); every later evaluation is one call through ctypes with pointers into numpy arrays,
on :func:`frame.native.thread_count` threads.
Where no compiler works (or ``PUSHBROOM_NO_CODEGEN`` is set), the CasADi virtual machine
evaluates a mapped Function instead (same equations, slower; :mod:`frame.native` says so once
per process).

Layout: input ``i`` is an (n, n_in_i) C-contiguous float64 array (observation-major); output
``j`` of shape (rows, cols) in CasADi is returned as (n, rows, cols), C-contiguous from the
compiled kernel (which stores CasADi's column-major blocks row-major).
"""

from __future__ import annotations

import ctypes
import math
import threading

import casadi as ca
import numpy as np

from .. import native

__all__ = ["BatchFunction", "generated_function"]

class BatchFunction:
    """A CasADi Function evaluated over a batch of observations at once.

    Parameters
    ----------
    function : casadi.Function
        Dense inputs (column vectors) and dense outputs.
    backend : {"auto", "c", "vm"}
        ``c`` requires a working compiler, ``vm`` forces the CasADi virtual machine, ``auto``
        compiles when it can and falls back to the virtual machine otherwise.
    """

    def __init__(self, function: ca.Function, backend: str = "auto"):
        if backend not in ("auto", "c", "vm"):
            raise ValueError(f"backend must be 'auto', 'c' or 'vm', found {backend!r}")
        self.function = function
        self.n_in = function.n_in()
        self.n_out = function.n_out()
        self.in_sizes = [function.size1_in(i) * function.size2_in(i) for i in range(self.n_in)]
        self.out_shapes = [(function.size1_out(j), function.size2_out(j)) for j in range(self.n_out)]
        for j in range(self.n_out):
            if function.nnz_out(j) != self.out_shapes[j][0] * self.out_shapes[j][1]:
                raise ValueError(f"output {j} of {function.name()} must be dense (use casadi.densify)")
        self._in_sizes_c = (ctypes.c_longlong * self.n_in)(*self.in_sizes)
        self._out_sizes_c = (ctypes.c_longlong * self.n_out)(*[r * c for r, c in self.out_shapes])
        self._c_function = None
        self.backend = "vm"
        if backend in ("auto", "c"):
            unit, symbol = native.casadi_source.batch_unit(function)
            try:
                self._c_function = native.function(unit, symbol, [ctypes.c_longlong] + [ctypes.c_void_p] * 5
                                                  + [ctypes.c_int])  # the last: the number of threads
                self.backend = "c"
            except native.NativeCodeUnavailable as exc:
                if backend == "c":
                    raise RuntimeError(f"compiling {function.name()} failed: {exc}") from exc
                native.report_fallback(str(exc))

    def __call__(self, *inputs: np.ndarray, rows=None, out=None) -> list:
        """Evaluate for n observations; inputs (n, n_in_i), outputs (n, rows, cols).

        ``rows`` (optional) has one entry per input: None, or an int array (n,) that picks the row
        of that input for every observation (input ``i`` is then (m_i, n_in_i), e.g. all blocks
        of a parameter set), so the gather happens inside the compiled loop instead of copying.
        ``out`` (optional): one array per output to write into, C-contiguous float64 of shape
        (n, rows, cols) (arrays of another shape or layout are ignored and new ones allocated):
        reusing the arrays of a previous evaluation saves allocating, and faulting in, the
        largest arrays of a problem on every iteration.
        """
        if len(inputs) != self.n_in:
            raise ValueError(f"{self.function.name()} takes {self.n_in} inputs, got {len(inputs)}")
        rows = [None] * self.n_in if rows is None else list(rows)
        if len(rows) != self.n_in:
            raise ValueError(f"rows must have one entry per input ({self.n_in}), found {len(rows)}")
        picked = [i for i, r in enumerate(rows) if r is not None]
        n = len(rows[picked[0]]) if picked else inputs[0].shape[0]
        arrays = []
        for i, array in enumerate(inputs):
            array = np.ascontiguousarray(array, dtype=np.float64)
            m = n if rows[i] is None else array.shape[0]
            # reshape(0, -1) is ambiguous for numpy: with no rows keep the given width.
            array = array.reshape(m, -1) if m else array.reshape(0, int(np.prod(array.shape[1:])))
            if array.shape[1] != self.in_sizes[i]:
                raise ValueError(
                    f"input {i} of {self.function.name()} must have {self.in_sizes[i]} values per observation, "
                    f"found {array.shape[1]}"
                )
            if rows[i] is not None:
                index = np.ascontiguousarray(rows[i], dtype=np.int64)
                if len(index) != n or (n and (index.min() < 0 or index.max() >= m)):
                    raise ValueError(
                        f"rows[{i}] of {self.function.name()} must hold {n} row numbers in [0, {m}), "
                        f"found {len(index)} in [{index.min() if len(index) else '-'}, {index.max() if len(index) else '-'}]"
                    )
                rows[i] = index
            arrays.append(array)
        return self._evaluate(n, arrays, rows, out)

    def _evaluate(self, n, arrays, rows, out=None):
        """Evaluate checked inputs: C-contiguous float64 (m_i, n_in_i) arrays and int64 row indices."""
        if n == 0:
            return [np.zeros((0, r, c)) for r, c in self.out_shapes]
        if self._c_function is not None:
            return self._call_c(n, arrays, rows, out)
        return self._call_vm(n, [a if r is None else a[r] for a, r in zip(arrays, rows)])

    def broadcast(self, *inputs) -> list:
        """Evaluate for inputs that broadcast against each other, like a numpy ufunc.

        Input ``i`` has shape ``S_i + (n_in_i,)`` (a scalar for a 1-wide input); the leading
        shapes broadcast to ``S``, and output ``j`` has shape ``S + (rows_j, cols_j)``.  An input
        given once for all (``S_i`` of size 1: a camera's rotation for many points) is read in
        place by the batch loop's row gather, never copied ``n`` times.
        """
        if len(inputs) != self.n_in:
            raise ValueError(f"{self.function.name()} takes {self.n_in} inputs, got {len(inputs)}")
        arrays = []
        for i, value in enumerate(inputs):
            array = np.asarray(value, dtype=np.float64)
            if array.ndim == 0 or array.shape[-1] != self.in_sizes[i]:
                if self.in_sizes[i] != 1:
                    raise ValueError(f"input {i} of {self.function.name()} must have shape (..., {self.in_sizes[i]}), "
                                     f"found {array.shape}")
                array = array[..., None]
            arrays.append(array)
        lead = np.broadcast_shapes(*(a.shape[:-1] for a in arrays))
        n = math.prod(lead)
        flat, rows, once = [], [], None
        for array, size in zip(arrays, self.in_sizes):
            if array.shape[:-1] == lead:
                flat.append(np.ascontiguousarray(array.reshape(n, size)))
                rows.append(None)
            elif array.size == size:  # one row for every observation
                once = np.zeros(n, dtype=np.int64) if once is None else once
                flat.append(np.ascontiguousarray(array.reshape(1, size)))
                rows.append(once)
            else:
                flat.append(np.ascontiguousarray(np.broadcast_to(array, lead + (size,)).reshape(n, size)))
                rows.append(None)
        outputs = self._evaluate(n, flat, rows)  # valid by construction: no checks
        return [o.reshape(lead + o.shape[1:]) for o in outputs]

    def _call_c(self, n, arrays, rows, out=None):
        out = list(out) if out is not None and len(out) == self.n_out else [None] * self.n_out
        outputs = [
            o if _usable_output(o, (n, r, c)) else np.empty((n, r, c))  # row-major per observation
            for o, (r, c) in zip(out, self.out_shapes)
        ]
        in_ptrs = (ctypes.c_void_p * self.n_in)(*[a.ctypes.data for a in arrays])
        out_ptrs = (ctypes.c_void_p * self.n_out)(*[o.ctypes.data for o in outputs])
        row_ptrs = (ctypes.c_void_p * self.n_in)(*[None if r is None else r.ctypes.data for r in rows])
        status = self._c_function(n, in_ptrs, self._in_sizes_c, row_ptrs, out_ptrs, self._out_sizes_c,
                                  native.thread_count())
        if status:
            raise RuntimeError(f"generated {self.function.name()} failed with status {status}")
        return outputs

    def _call_vm(self, n, arrays):
        mapped = self.function.map(n)
        results = mapped(*[a.T for a in arrays])
        if self.n_out == 1:
            results = [results]
        out = []
        for (r, c), value in zip(self.out_shapes, results):
            value = np.asarray(value, dtype=float).reshape(r, n, c)  # horzcat of n (r, c) blocks
            out.append(value.transpose(1, 0, 2))
        return out


def _usable_output(array, shape) -> bool:
    return (
        isinstance(array, np.ndarray)
        and array.shape == shape
        and array.dtype == np.float64
        and array.flags.c_contiguous
        and array.flags.writeable
    )


_generated: dict = {}
_generated_lock = threading.Lock()


def generated_function(key, build) -> BatchFunction:
    """The :class:`BatchFunction` of the ``casadi.Function`` that ``build()`` returns, built once per process.

    For the numeric evaluation (values and Jacobians) of an equation written once as CasADi SX:
    ``key`` names the equation and everything ``build`` depends on.  While
    ``PUSHBROOM_NO_CODEGEN`` is set the CasADi virtual machine evaluates it, also when this
    process compiled it before.
    """
    key = (key, native.disabled_reason() is not None)
    batch = _generated.get(key)
    if batch is None:
        with _generated_lock:
            batch = _generated.get(key)
            if batch is None:
                batch = BatchFunction(build())
                _generated[key] = batch
    return batch
