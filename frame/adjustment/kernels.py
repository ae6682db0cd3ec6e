"""Compiled block kernels of the normal equations, with numpy as the fallback.

Forming the normal equations is a few block operations repeated over every observation and every
pair of point incidences.  numpy does each as several passes over memory (a gather, a stacked
matrix product, a sort-free scatter by ``bincount`` per component) with large temporaries; a
tight C loop does gather, product and accumulation in one pass.  The C sources
(``frame/native/src/<kernel>.c``) are built by :mod:`frame.native` once per combination of block
sizes (compile-time constants passed as ``-D`` flags, so that the tiny products are unrolled) and
cached on disk like the generated residual code of :mod:`frame.adjustment.codegen`; when no
compiler works, or ``PUSHBROOM_NO_CODEGEN`` is set, :func:`available` is False and callers use
their numpy path.

Kernels (all arrays C-contiguous float64 / int64; every index is checked against its array
before anything is written and an out-of-range one raises IndexError, unless ``check=False``:
the normal equations pass that for the index arrays their structure built and checked once, since
a second pass over millions of pair indices per iteration costs a tenth of the solve):

- ``gram_scatter``:  out[index[i]] += sign * A_i^T B_i  for A (n, m, ka), B (n, m, kb),
  out (n_bins, ka, kb);
- ``pair_products``: out[slot[p]] -= Y[ia[p]] W[ib[p]]^T  for Y (n_y, ka, d), W (n_w, kb, d),
  out (n_slots, ka, kb): the Schur term of the reduced normal equations;
- ``matmul_gather_scatter``: out[out_index[i]] += sign * A_i B[b_index[i]]  for A (n, p, q),
  B (n_b, q, r), out (n_out, p, r) (``out_index`` None: out[i]);
- ``scatter_rows``:  out[index[i]] += values[i]  for values (n, w), out (n_bins, w);
- ``scale_rows_columns``: J_i[r, c] *= row_scale[i, r] * column_scale[index[i], c] in place for
  J (n, m, k): whitening of a Jacobian and zeroing of the fixed columns of its blocks, one pass;
- ``quadratic_rows``: out[i, r] += factor * A_i[r] Q_i B_i[r]^T with Q_i a block read in place
  from a larger array (a dense cofactor matrix, or stacked blocks): the per-observation quadratic
  forms diag(J Q J^T) of the redundancy numbers, without gathering the blocks;
- ``strided_block_matmul``: out[out_index[p]] += sign * Q_p Y[y_index[p]] with Q_p likewise read
  in place (the reduced-point cofactors Q_re = -Q_rr W V^-1 over point incidences).
"""

from __future__ import annotations

import numpy as np

from .. import native
from ..native import DBL, I64, INT, PTR

__all__ = ["available", "gram_scatter", "pair_products", "matmul_gather_scatter", "scatter_rows",
           "scale_rows_columns", "quadratic_rows", "strided_block_matmul", "group_normal_equations"]

#: Argument types of every kernel of ``frame/native/src``; the sized ones (block sizes S1, S2,
#: ...) are built once per size combination, about three times faster than loops over run-time sizes.
#: The last argument of every kernel is the number of threads (:func:`frame.native.thread_count`).
_ARGTYPES = {
    "gram_scatter": [I64, PTR, PTR, PTR, I64, PTR, DBL, INT, INT],
    "pair_products": [I64, PTR, I64, PTR, I64, PTR, I64, PTR, PTR, PTR, INT, INT],
    "matmul_gather_scatter": [I64, PTR, PTR, PTR, I64, PTR, I64, PTR, DBL, INT, INT, INT],
    "scale_rows_columns": [I64, PTR, PTR, PTR, I64, PTR, INT, INT],
    "quadratic_rows": [I64, PTR, PTR, PTR, I64, PTR, I64, PTR, DBL, INT, INT],
    "strided_block_matmul": [I64, PTR, I64, PTR, I64, PTR, I64, PTR, PTR, I64, PTR, DBL, INT, INT],
    "scatter_rows": [I64, I64, PTR, I64, PTR, PTR, INT, INT],
    "group_normal_equations": [I64] + [PTR] * 13 + [INT],
}


def _unit(name: str, defines: tuple = ()) -> native.BuildUnit:
    stem = name + "".join(f"_{value}" for _, value in defines if str(value).isdigit())
    return native.source_unit(stem, f"{name}.c", defines)


def _entry(name: str, sizes: tuple = ()):
    """The ctypes entry of kernel ``name`` for block sizes ``sizes`` (S1, S2, ...), built on first use.

    Raises :class:`frame.native.NativeCodeUnavailable` when it cannot be had.
    """
    defines = tuple((f"S{i + 1}", int(v)) for i, v in enumerate(sizes))
    return native.function(_unit(name, defines), name, _ARGTYPES[name])


def available() -> bool:
    """True when the compiled kernels can be used (a compiler, and codegen not disabled).

    When they cannot, the first call of a process says so on stderr (:mod:`frame.native`).
    """
    return native.function_or_none(_unit("scatter_rows"), "scatter_rows", _ARGTYPES["scatter_rows"]) is not None


def _f64(a):
    return np.ascontiguousarray(a, dtype=np.float64)


def _i64(a):
    return np.ascontiguousarray(a, dtype=np.int64)


def _check_status(status, name):
    if status:
        raise IndexError(f"{name}: a block index is out of range (nothing was written)")


def _check_out(out, shape):
    if out.dtype != np.float64 or not out.flags.c_contiguous or out.shape != shape:
        raise ValueError(f"output must be a C-contiguous float64 array of shape {shape}, found {out.shape}")


def gram_scatter(A: np.ndarray, B: np.ndarray, index: np.ndarray, out: np.ndarray, sign: float = 1.0, check: bool = True):
    """out[index[i]] += sign * A_i^T B_i, in place.

    Parameters
    ----------
    A : ndarray, shape (n, m, ka)
    B : ndarray, shape (n, m, kb)
    index : ndarray of int, shape (n,), values in [0, n_bins)
    out : ndarray, shape (n_bins, ka, kb), C-contiguous float64 (modified)
    """
    A, B, index = _f64(A), _f64(B), _i64(index)
    n, m, ka = A.shape
    kb = B.shape[2]
    _check_out(out, (out.shape[0], ka, kb))
    if n:
        status = _entry("gram_scatter", (m, ka, kb))(
            n, A.ctypes.data, B.ctypes.data, index.ctypes.data, out.shape[0], out.ctypes.data, sign, check,
            native.thread_count(),
        )
        _check_status(status, "gram_scatter")


def pair_products(
    Y: np.ndarray, W: np.ndarray, ia: np.ndarray, ib: np.ndarray, slot: np.ndarray, out: np.ndarray, check: bool = True
):
    """out[slot[p]] -= Y[ia[p]] W[ib[p]]^T, in place.

    Parameters
    ----------
    Y : ndarray, shape (n_y, ka, d)
    W : ndarray, shape (n_w, kb, d)
    ia, ib, slot : ndarray of int, shape (n_pairs,)
    out : ndarray, shape (n_slots, ka, kb), C-contiguous float64 (modified)
    """
    Y, W = _f64(Y), _f64(W)
    ia, ib, slot = _i64(ia), _i64(ib), _i64(slot)
    _, ka, d = Y.shape
    kb = W.shape[1]
    _check_out(out, (out.shape[0], ka, kb))
    if len(ia):
        if not len(ia) == len(ib) == len(slot):
            raise ValueError(f"ia, ib and slot must have one entry per pair, found {len(ia)}, {len(ib)}, {len(slot)}")
        status = _entry("pair_products", (ka, kb, d))(
            len(ia), ia.ctypes.data, len(Y), ib.ctypes.data, len(W), slot.ctypes.data, out.shape[0],
            Y.ctypes.data, W.ctypes.data, out.ctypes.data, check, native.thread_count(),
        )
        _check_status(status, "pair_products")


def scatter_rows(index: np.ndarray, values: np.ndarray, out: np.ndarray, check: bool = True):
    """out[index[i]] += values[i], in place; values (n, w), out (n_bins, w) C-contiguous float64."""
    values, index = _f64(values), _i64(index)
    n = len(values)
    w = values.reshape(n, -1).shape[1] if n else 0
    _check_out(out, (out.shape[0], w) if out.ndim == 2 else out.shape)
    if n:
        status = _entry("scatter_rows")(n, w, index.ctypes.data, out.shape[0], values.ctypes.data, out.ctypes.data, check,
                                        native.thread_count())
        _check_status(status, "scatter_rows")


def matmul_gather_scatter(
    A, B, b_index, out, out_index=None, sign: float = 1.0, transpose_a: bool = False, check: bool = True,
    overwrite: bool = False,
):
    """out[out_index[i]] += sign * A_i B[b_index[i]], in place (out[i] when ``out_index`` is None).

    With ``overwrite`` (only without ``out_index``) out[i] = sign * A_i B[b_index[i]]: the
    previous contents of ``out`` are never read, so it may be an uninitialised workspace.

    Parameters
    ----------
    A : ndarray, shape (n, p, q), or (n, q, p) with ``transpose_a`` (then A_i^T is used)
    B : ndarray, shape (n_b, q, r)
    b_index : ndarray of int, shape (n,)
    out : ndarray, shape (n_out, p, r), C-contiguous float64 (modified)
    out_index : ndarray of int, shape (n,), or None
    """
    A, B, b_index = _f64(A), _f64(B), _i64(b_index)
    n, p, q = A.shape
    if transpose_a:
        p, q = q, p
    r = B.shape[2]
    _check_out(out, (out.shape[0], p, r))
    if overwrite and out_index is not None:
        raise ValueError("overwrite needs out_index=None (every output block written once)")
    if out_index is None:
        if out.shape[0] < n:
            raise ValueError(f"output must have at least {n} blocks without out_index, found {out.shape[0]}")
        out_pointer = None
    else:
        out_index = _i64(out_index)
        out_pointer = out_index.ctypes.data
    if n:
        status = _entry("matmul_gather_scatter", (p, q, r, int(transpose_a)))(
            n, A.ctypes.data, B.ctypes.data, b_index.ctypes.data, len(B), out_pointer, out.shape[0], out.ctypes.data, sign, check,
            int(overwrite), native.thread_count(),
        )
        _check_status(status, "matmul_gather_scatter")


def scale_rows_columns(J: np.ndarray, row_scale=None, index=None, column_scale=None, check: bool = True):
    """J[i, r, c] *= row_scale[i, r] * column_scale[index[i], c], in place.

    Parameters
    ----------
    J : ndarray, shape (n, m, k), C-contiguous float64 (modified)
    row_scale : ndarray, shape (n, m), or None (1)
    index : ndarray of int, shape (n,), values in [0, n_blocks); needed with ``column_scale``
    column_scale : ndarray, shape (n_blocks, k), or None (1)
    """
    n, m, k = J.shape
    _check_out(J, (n, m, k))
    if row_scale is not None:
        row_scale = _f64(row_scale)
        if row_scale.shape != (n, m):
            raise ValueError(f"row_scale must have shape {(n, m)}, found {row_scale.shape}")
    if column_scale is not None:
        column_scale = _f64(column_scale)
        index = _i64(index)
        if column_scale.ndim != 2 or column_scale.shape[1] != k or index.shape != (n,):
            raise ValueError(
                f"column_scale must have shape (n_blocks, {k}) and index shape ({n},), "
                f"found {column_scale.shape} and {index.shape}"
            )
    if n and (row_scale is not None or column_scale is not None):
        status = _entry("scale_rows_columns", (m, k))(
            n, J.ctypes.data, None if row_scale is None else row_scale.ctypes.data,
            None if column_scale is None else index.ctypes.data,
            0 if column_scale is None else len(column_scale),
            None if column_scale is None else column_scale.ctypes.data, check, native.thread_count(),
        )
        _check_status(status, "scale_rows_columns")


def _block_bases(Q, base, ld, rows, cols, name):
    Q, base = _f64(Q), _i64(base)
    if ld < cols:
        raise ValueError(f"{name}: the row stride ld={ld} is smaller than the block width {cols}")
    return Q.reshape(-1), base


def quadratic_rows(A, B, Q, base, ld: int, out, factor: float = 1.0, check: bool = True):
    """out[i, r] += factor * sum_uv A[i, r, u] Q[base[i] + u * ld + v] B[i, r, v], in place.

    Parameters
    ----------
    A : ndarray, shape (n, m, ka)
    B : ndarray, shape (n, m, kb)
    Q : ndarray (any shape, read as flat C-ordered float64)
        Holds the (ka, kb) block of observation i at flat offset ``base[i]``, rows ``ld`` apart:
        for a dense (N, N) matrix and the block at (row a, column b), base = a * N + b, ld = N;
        for stacked blocks (n_blocks, ka, kb), base = block * ka * kb, ld = kb.
    base : ndarray of int, shape (n,)
    out : ndarray, shape (n, m), C-contiguous float64 (modified)
    """
    A, B = _f64(A), _f64(B)
    n, m, ka = A.shape
    kb = B.shape[2]
    flat, base = _block_bases(Q, base, ld, ka, kb, "quadratic_rows")
    _check_out(out, (n, m))
    if B.shape[:2] != (n, m) or base.shape != (n,):
        raise ValueError(f"B must have shape ({n}, {m}, kb) and base ({n},), found {B.shape} and {base.shape}")
    if n:
        status = _entry("quadratic_rows", (m, ka, kb))(
            n, A.ctypes.data, B.ctypes.data, flat.ctypes.data, len(flat), base.ctypes.data, int(ld),
            out.ctypes.data, float(factor), check, native.thread_count(),
        )
        _check_status(status, "quadratic_rows")


def strided_block_matmul(Q, base, ld: int, rows: int, Y, y_index, out, out_index, sign: float = 1.0, check: bool = True):
    """out[out_index[p]] += sign * Q_p Y[y_index[p]], in place.

    Parameters
    ----------
    Q : ndarray (read as flat C-ordered float64)
        Holds block p, (rows, q), at flat offset ``base[p]`` with rows ``ld`` apart (see
        :func:`quadratic_rows`).
    base : ndarray of int, shape (n,)
    Y : ndarray, shape (n_y, q, r)
    y_index, out_index : ndarray of int, shape (n,)
    out : ndarray, shape (n_out, rows, r), C-contiguous float64 (modified)
    """
    Y = _f64(Y)
    _, q, r = Y.shape
    flat, base = _block_bases(Q, base, ld, rows, q, "strided_block_matmul")
    y_index, out_index = _i64(y_index), _i64(out_index)
    _check_out(out, (out.shape[0], rows, r))
    if not len(base) == len(y_index) == len(out_index):
        raise ValueError(
            f"base, y_index and out_index need one entry per block, found {len(base)}, {len(y_index)}, {len(out_index)}"
        )
    if len(base):
        status = _entry("strided_block_matmul", (rows, q, r))(
            len(base), flat.ctypes.data, len(flat), base.ctypes.data, int(ld), Y.ctypes.data, len(Y),
            y_index.ctypes.data, out.ctypes.data, out.shape[0], out_index.ctypes.data, float(sign), check,
            native.thread_count(),
        )
        _check_status(status, "strided_block_matmul")


def _group_defines(m: int, dims: tuple, pairs: tuple, point_dim: int) -> tuple:
    """The -D layout of ``group_normal_equations.c`` for one residual group (see that file)."""
    inputs = " ".join(f"INPUT({a},{k})" for a, k in enumerate(dims))
    pair_list = " ".join(f"PAIR({q},{a},{b},{dims[a]},{dims[b]})" for q, (a, b) in enumerate(pairs))
    return (("GROUP_M", int(m)), ("GROUP_INPUTS", inputs), ("GROUP_PAIRS", pair_list), ("GROUP_POINT_DIM", int(point_dim)))


def group_normal_equations(residual, reduced, pairs, point=None):
    """The normal-equation blocks of one residual group in one pass over its observations.

    For every observation i (whitened residual r_i (m,), tangent Jacobians J_a,i (m, k_a) of
    the reduced inputs and J_e,i (m, d) of the eliminated point):

        U_q[slot_q[i]]      += J_a,i^T J_b,i          for every pair q = (a, b)
        b_a[node_a[i]]      -= J_a,i^T r_i            for every reduced input a
        V[point[i]]         += J_e,i^T J_e,i,   b_e[point[i]] -= J_e,i^T r_i
        W_a[incidence_a[i]] += J_a,i^T J_e,i

    Each Jacobian is read once (the separate kernels read it once per product).

    Parameters
    ----------
    residual : ndarray, shape (n, m)
    reduced : list of (J (n, m, k_a), node (n,), b (n_nodes, k_a)) -- b modified
    pairs : list of (a, b, slot (n,), U (n_slots, k_a, k_b)) -- U modified; a, b positions in ``reduced``
    point : None or (J_e (n, m, d), point (n,), V (n_p, d, d), b_e (n_p, d), [(incidence (n,), W (n_inc, k_a, d))] per reduced input)
    """
    residual = _f64(residual)
    n, m = residual.shape
    jac = [_f64(j) for j, _, _ in reduced]
    dims = tuple(int(j.shape[2]) for j in jac)
    nodes = [_i64(x) for _, x, _ in reduced]
    b_out = [b for _, _, b in reduced]
    for j, b, k in zip(jac, b_out, dims):
        if j.shape[:2] != (n, m):
            raise ValueError(f"every Jacobian must have shape ({n}, {m}, k), found {j.shape}")
        _check_out(b, (b.shape[0], k))
    slots = [_i64(s) for _, _, s, _ in pairs]
    u_out = [u for _, _, _, u in pairs]
    for (a, b, _, u) in pairs:
        _check_out(u, (u.shape[0], dims[a], dims[b]))
    limits = [len(b) for b in b_out] + [len(u) for u in u_out]
    d = 0
    if point is not None:
        je, points, V, b_e, w_parts = point
        je, points = _f64(je), _i64(points)
        d = int(je.shape[2])
        _check_out(V, (V.shape[0], d, d))
        _check_out(b_e, (V.shape[0], d))
        incidences = [_i64(x) for x, _ in w_parts]
        w_out = [w for _, w in w_parts]
        for w, k in zip(w_out, dims):
            _check_out(w, (w.shape[0], k, d))
        limits += [len(V)] + [len(w) for w in w_out]
    for array in [*nodes, *slots] + ([points, *incidences] if point is not None else []):
        if array.shape != (n,):
            raise ValueError(f"every index array must have shape ({n},), found {array.shape}")
    if n == 0:
        return
    defines = _group_defines(m, dims, tuple((a, b) for a, b, _, _ in pairs), d)
    stem = f"group_normal_equations_{m}_{'x'.join(map(str, dims)) or 'none'}_{len(pairs)}_{d}"
    unit = native.source_unit(stem, "group_normal_equations.c", defines)
    entry = native.function(unit, "group_normal_equations", _ARGTYPES["group_normal_equations"])

    def pointers(arrays):
        return (PTR * max(len(arrays), 1))(*[a.ctypes.data for a in arrays])

    limit = np.asarray(limits, dtype=np.int64)
    keep = [jac, nodes, b_out, slots, u_out, limit]  # alive during the call
    args = [n, residual.ctypes.data, pointers(jac), pointers(nodes), pointers(b_out), pointers(slots),
            pointers(u_out), limit.ctypes.data]
    if point is not None:
        keep += [je, points, incidences, w_out]
        args += [je.ctypes.data, points.ctypes.data, V.ctypes.data, b_e.ctypes.data, pointers(incidences),
                 pointers(w_out)]
    else:
        args += [None, None, None, None, None, None]
    status = entry(*args, native.thread_count())
    del keep
    _check_status(status, "group_normal_equations")
