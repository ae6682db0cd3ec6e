"""BatchFunction: generated C and the CasADi virtual machine give the same numbers; the cache works."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from frame.adjustment.codegen import BatchFunction
from frame.native import build, cache_directory, compiler_available, registry

needs_compiler = pytest.mark.skipif(not compiler_available(), reason="no C compiler (or PUSHBROOM_NO_CODEGEN set)")


def nontrivial_function(name="test_batch_function", variant=0.0):
    """Three inputs of different widths; a vector, a 2x3 matrix and a Jacobian as outputs."""
    x = ca.SX.sym("x", 3)
    y = ca.SX.sym("y", 2)
    z = ca.SX.sym("z", 4)
    e = ca.vertcat(
        ca.sin(x[0]) * ca.exp(y[1]) + z[3] ** 2 + variant,
        ca.atan2(x[1], y[0]) * ca.cos(z[0] * x[2]),
        ca.sqrt(1.0 + ca.sumsqr(z)) / (2.0 + ca.tanh(x[0] * y[0])),
    )
    m = ca.reshape(ca.vertcat(x[0] * z[1], y[0] * z[0], z[1] / (1.0 + x[2] ** 2), ca.cos(z[2]), x[1] ** 3, y[1] - z[3]), 2, 3)
    jac = ca.densify(ca.jacobian(e, ca.vertcat(x, y, z)))
    return ca.Function(name, [x, y, z], [e, m, jac], ["x", "y", "z"], ["e", "m", "jacobian"])


def random_inputs(n, seed=0):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, 3)), rng.normal(size=(n, 2)), rng.normal(size=(n, 4))


@pytest.fixture
def isolated_cache(fresh_native):
    """Kernels compiled into an empty cache, with nothing loaded in this process yet."""
    assert cache_directory() == fresh_native
    return fresh_native


@needs_compiler
def test_c_and_vm_backends_agree(isolated_cache):
    function = nontrivial_function()
    c = BatchFunction(function, backend="c")
    vm = BatchFunction(function, backend="vm")
    assert (c.backend, vm.backend) == ("c", "vm")
    inputs = random_inputs(257)
    out_c, out_vm = c(*inputs), vm(*inputs)
    assert [o.shape for o in out_c] == [(257, 3, 1), (257, 2, 3), (257, 3, 9)]
    for a, b in zip(out_c, out_vm):
        assert a.shape == b.shape
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    # Both agree with the Function called on one observation (row-major (rows, cols) layout).
    for k in (0, 100, 256):
        direct = function(inputs[0][k], inputs[1][k], inputs[2][k])
        for value, a in zip(direct, out_c):
            np.testing.assert_allclose(a[k], np.asarray(value), rtol=1e-12, atol=1e-14)


def test_vm_backend_matches_direct_calls():
    """Independent of any compiler: the mapped VM gives what one call per observation gives."""
    function = nontrivial_function()
    vm = BatchFunction(function, backend="vm")
    inputs = random_inputs(9, seed=1)
    out = vm(*inputs)
    for k in range(9):
        for value, a in zip(function(inputs[0][k], inputs[1][k], inputs[2][k]), out):
            np.testing.assert_allclose(a[k], np.asarray(value), rtol=1e-14, atol=1e-15)


@needs_compiler
def test_the_compiled_kernel_is_cached_on_disk_and_reused(isolated_cache, monkeypatch):
    function = nontrivial_function()
    first = BatchFunction(function, backend="c")
    kernels = sorted(isolated_cache.glob("residual_test_batch_function-*.so"))
    assert len(kernels) == 1
    before = kernels[0].stat()
    expected = first(*random_inputs(5))

    # A new process would start with nothing loaded: forget the kernel, forbid compiling.
    registry.reset()

    def no_compiler(command):
        raise AssertionError(f"the kernel was compiled again: {command}")

    monkeypatch.setattr(build, "run_compiler", no_compiler)
    second = BatchFunction(function, backend="c")
    assert second.backend == "c"
    assert sorted(isolated_cache.glob("residual_*.so")) == kernels
    after = kernels[0].stat()
    assert (after.st_ino, after.st_mtime_ns, after.st_size) == (before.st_ino, before.st_mtime_ns, before.st_size)
    for a, b in zip(second(*random_inputs(5)), expected):
        np.testing.assert_array_equal(a, b)
    # Nothing but the kernel and its manifest is left behind (scratch directories are removed).
    assert sorted(p.name for p in isolated_cache.iterdir()) == [kernels[0].with_suffix(".json").name, kernels[0].name]


@needs_compiler
def test_different_functions_get_different_kernels(isolated_cache):
    a = BatchFunction(nontrivial_function(variant=0.0), backend="c")
    b = BatchFunction(nontrivial_function(variant=1.0), backend="c")
    assert len(list(isolated_cache.glob("residual_*.so"))) == 2
    inputs = random_inputs(4)
    np.testing.assert_allclose(b(*inputs)[0][:, 0] - a(*inputs)[0][:, 0], 1.0, rtol=0, atol=1e-12)


def test_no_codegen_falls_back_to_the_vm(isolated_cache, monkeypatch, capsys):
    monkeypatch.setenv("PUSHBROOM_NO_CODEGEN", "1")
    assert not compiler_available()
    function = nontrivial_function(name="test_no_codegen")
    batch = BatchFunction(function, backend="auto")
    assert batch.backend == "vm"
    assert "compiled kernels are not used (PUSHBROOM_NO_CODEGEN is set)" in capsys.readouterr().err
    with pytest.raises(RuntimeError, match="test_no_codegen"):
        BatchFunction(function, backend="c")
    assert not isolated_cache.exists()  # nothing was compiled
    inputs = random_inputs(6)
    reference = BatchFunction(function, backend="vm")(*inputs)
    for a, b in zip(batch(*inputs), reference):
        np.testing.assert_array_equal(a, b)


@needs_compiler
def test_no_codegen_is_honoured_after_a_kernel_was_loaded_in_this_process(isolated_cache, monkeypatch):
    """Setting PUSHBROOM_NO_CODEGEN later in the process still selects the virtual machine."""
    function = nontrivial_function(name="test_no_codegen_late")
    assert BatchFunction(function, backend="c").backend == "c"
    monkeypatch.setenv("PUSHBROOM_NO_CODEGEN", "1")
    assert BatchFunction(function, backend="auto").backend == "vm"
    with pytest.raises(RuntimeError):
        BatchFunction(function, backend="c")


@pytest.mark.parametrize("backend", ["c", "vm"])
def test_wrong_input_widths_raise(backend, isolated_cache):
    if backend == "c" and not compiler_available():
        pytest.skip("no C compiler")
    batch = BatchFunction(nontrivial_function(), backend=backend)
    x, y, z = random_inputs(5)
    with pytest.raises(ValueError, match="input 1 .* 2 values per observation, found 3"):
        batch(x, np.zeros((5, 3)), z)
    with pytest.raises(ValueError, match="input 0 .* 3 values per observation, found 2"):
        batch(x[:, :2], y, z)
    with pytest.raises(ValueError, match="takes 3 inputs, got 2"):
        batch(x, y)
    # Zero observations: empty outputs of the right shapes.
    empty = batch(np.zeros((0, 3)), np.zeros((0, 2)), np.zeros((0, 4)))
    assert [e.shape for e in empty] == [(0, 3, 1), (0, 2, 3), (0, 3, 9)]


def test_bad_backend_and_sparse_outputs_are_refused():
    with pytest.raises(ValueError, match="backend"):
        BatchFunction(nontrivial_function(), backend="gpu")
    x = ca.SX.sym("x", 2)
    sparse = ca.Function("sparse_out", [x], [ca.jacobian(ca.vertcat(x[0] ** 2, x[1]), x)])
    with pytest.raises(ValueError, match="dense"):
        BatchFunction(sparse, backend="vm")


@pytest.mark.parametrize("backend", [pytest.param("c", marks=needs_compiler), "vm"])
def test_rows_gather_inside_the_batch(backend):
    """rows=[index, None, index]: the same numbers as evaluating the gathered rows, every output
    C-contiguous from the compiled kernel."""
    function = nontrivial_function()
    batch = BatchFunction(function, backend=backend)
    x_all, _, z_all = random_inputs(7, seed=3)
    _, y, _ = random_inputs(40, seed=4)
    rng = np.random.default_rng(5)
    ix, iz = rng.integers(0, 7, 40), rng.integers(0, 7, 40)
    gathered = batch(x_all[ix], y, z_all[iz])
    picked = batch(x_all, y, z_all, rows=[ix, None, iz])
    for a, b in zip(gathered, picked):
        np.testing.assert_array_equal(a, b)
        if backend == "c":
            assert b.flags.c_contiguous
    with pytest.raises(ValueError, match=r"rows\[0\].*\[0, 7\)"):
        batch(x_all, y, z_all, rows=[np.append(ix[:-1], 7), None, iz])
    with pytest.raises(ValueError, match="one entry per input"):
        batch(x_all, y, z_all, rows=[ix, None])


@needs_compiler
def test_outputs_are_written_into_given_arrays(isolated_cache):
    """``out=``: suitable arrays are overwritten (same objects, same values as a fresh call); others are replaced."""
    c = BatchFunction(nontrivial_function(), backend="c")
    fresh = c(*random_inputs(40, seed=1))
    buffers = [np.full_like(o, np.nan) for o in fresh]
    buffers[1] = np.zeros((40, 3, 2))  # wrong shape: not usable
    reused = c(*random_inputs(40, seed=1), out=buffers)
    assert reused[0] is buffers[0] and reused[2] is buffers[2]
    assert reused[1] is not buffers[1]
    for a, b in zip(reused, fresh):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("backend", [pytest.param("c", marks=needs_compiler), "vm"])
def test_broadcast_evaluates_like_a_ufunc(backend):
    """Leading shapes broadcast; an input given once is read for every observation (no copies);
    a 1-wide input may be a scalar; outputs keep the broadcast shape."""
    batch = BatchFunction(nontrivial_function(), backend=backend)
    x, y, z = random_inputs(12, seed=6)
    grid = batch.broadcast(x.reshape(3, 4, 3), y[0], z[:4])  # (3, 4), (), (4,) leading shapes
    assert [g.shape for g in grid] == [(3, 4, 3, 1), (3, 4, 2, 3), (3, 4, 3, 9)]
    xs = x.reshape(12, 3)
    direct = batch(xs, np.tile(y[0], (12, 1)), np.tile(z[:4], (3, 1)))
    for a, b in zip(grid, direct):
        np.testing.assert_array_equal(a.reshape(b.shape), b)
    w = ca.SX.sym("w")
    square = BatchFunction(ca.Function("square", [w], [w * w]), backend=backend)
    np.testing.assert_array_equal(square.broadcast(3.0)[0], [[9.0]])
    np.testing.assert_array_equal(square.broadcast(np.arange(4.0))[0][:, 0, 0], np.arange(4.0) ** 2)
    with pytest.raises(ValueError, match=r"input 1 .* shape \(\.\.\., 2\)"):
        batch.broadcast(x, np.zeros((12, 3)), z)


def test_generated_functions_are_built_once_and_follow_no_codegen(monkeypatch):
    from frame.adjustment.codegen import generated_function

    builds = []

    def build():
        builds.append(1)
        v = ca.SX.sym("v")
        return ca.Function("generated_once_test", [v], [v + 1])

    monkeypatch.delenv("PUSHBROOM_NO_CODEGEN", raising=False)
    first = generated_function("generated_once_test", build)
    assert generated_function("generated_once_test", build) is first and len(builds) == 1
    monkeypatch.setenv("PUSHBROOM_NO_CODEGEN", "1")
    vm = generated_function("generated_once_test", build)
    assert vm.backend == "vm" and vm is not first
    np.testing.assert_array_equal(vm.broadcast([1.0, 2.0])[0][:, 0, 0], [2.0, 3.0])
