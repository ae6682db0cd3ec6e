"""The compiled kernels on 1, 2, 3 and 5 threads give the same numbers to the last bit (and the
right ones: numpy's), for balanced and lopsided block indices; PUSHBROOM_THREADS is validated."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from frame import native
from frame.adjustment import kernels
from frame.adjustment.codegen import BatchFunction
from frame.errors import InputError

pytestmark = pytest.mark.skipif(not kernels.available(), reason="no compiled kernels (PUSHBROOM_NO_CODEGEN set)")

THREADS = ("1", "2", "3", "5")
N = 6000  # several PB_GRAIN (512) per thread, so that every count of THREADS really splits
rng = np.random.default_rng(15)


def indices(kind: str, n: int, n_out: int) -> np.ndarray:
    """Block indices: uniform, all in a few blocks (lopsided), one block only, or sorted runs."""
    if kind == "uniform":
        return rng.integers(0, n_out, n)
    if kind == "lopsided":
        return np.where(rng.random(n) < 0.9, 0, rng.integers(0, n_out, n))
    if kind == "one block":
        return np.full(n, n_out - 1)
    return np.sort(rng.integers(0, n_out, n))


def on_threads(monkeypatch, compute):
    """compute() once per thread count of THREADS: a list of results (lists of arrays)."""
    results = []
    for count in THREADS:
        monkeypatch.setenv("PUSHBROOM_THREADS", count)
        results.append([np.array(a, copy=True) for a in compute()])
    return results


def assert_bit_identical(results):
    for other in results[1:]:
        for a, b in zip(results[0], other):
            assert a.shape == b.shape and np.array_equal(a, b, equal_nan=True), "differs from one thread"
            assert a.tobytes() == b.tobytes()


KINDS = ("uniform", "lopsided", "one block", "sorted")


@pytest.mark.parametrize("kind", KINDS)
def test_gram_scatter_pair_products_and_scatter_rows(monkeypatch, kind):
    A, B = rng.standard_normal((N, 2, 6)), rng.standard_normal((N, 2, 3))
    index = indices(kind, N, 40)
    Y, W = rng.standard_normal((300, 6, 3)), rng.standard_normal((200, 6, 3))
    ia, ib, slot = rng.integers(0, 300, N), rng.integers(0, 200, N), indices(kind, N, 50)
    values = rng.standard_normal((N, 7))

    def compute():
        gram, pairs, rows = np.ones((40, 6, 3)), np.ones((50, 6, 6)), np.zeros((40, 7))
        kernels.gram_scatter(A, B, index, gram, sign=-1.0)
        kernels.pair_products(Y, W, ia, ib, slot, pairs)
        kernels.scatter_rows(index, values, rows)
        return gram, pairs, rows

    results = on_threads(monkeypatch, compute)
    assert_bit_identical(results)
    gram, pairs, rows = results[0]
    expected = np.ones((40, 6, 3))
    np.add.at(expected, index, -np.einsum("nmp,nmq->npq", A, B))
    np.testing.assert_allclose(gram, expected, rtol=1e-12, atol=1e-12)
    expected = np.ones((50, 6, 6))
    np.add.at(expected, slot, -np.einsum("npk,nqk->npq", Y[ia], W[ib]))
    np.testing.assert_allclose(pairs, expected, rtol=1e-12, atol=1e-12)
    expected = np.zeros((40, 7))
    np.add.at(expected, index, values)
    np.testing.assert_allclose(rows, expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("kind", KINDS)
def test_gather_scatter_products_and_per_observation_kernels(monkeypatch, kind):
    A = rng.standard_normal((N, 3, 6))
    Bm = rng.standard_normal((80, 6, 2))
    b_index, out_index = rng.integers(0, 80, N), indices(kind, N, 30)
    Q = rng.standard_normal((500, 6, 6))
    base = rng.integers(0, 500, N) * 36
    J = rng.standard_normal((N, 2, 6))
    row_scale, column_scale, column_index = rng.random((N, 2)), rng.random((30, 6)), indices(kind, N, 30)
    Yq = rng.standard_normal((90, 6, 3))

    def compute():
        gathered, own = np.zeros((30, 3, 2)), np.empty((N, 3, 2))
        kernels.matmul_gather_scatter(A, Bm, b_index, gathered, out_index=out_index, sign=0.5)
        kernels.matmul_gather_scatter(A, Bm, b_index, own, overwrite=True)
        quadratic = np.zeros((N, 2))
        kernels.quadratic_rows(J, J, Q, base, 6, quadratic)
        scaled = J.copy()
        kernels.scale_rows_columns(scaled, row_scale, column_index, column_scale)
        strided = np.zeros((30, 6, 3))
        kernels.strided_block_matmul(Q, base, 6, 6, Yq, b_index % 90, strided, out_index, sign=-1.0)
        return gathered, own, quadratic, scaled, strided

    results = on_threads(monkeypatch, compute)
    assert_bit_identical(results)
    gathered, own, quadratic, scaled, strided = results[0]
    expected = np.zeros((30, 3, 2))
    np.add.at(expected, out_index, 0.5 * np.einsum("npq,nqr->npr", A, Bm[b_index]))
    np.testing.assert_allclose(gathered, expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(own, np.einsum("npq,nqr->npr", A, Bm[b_index]), rtol=1e-12, atol=1e-12)
    blocks = Q.reshape(-1)[base[:, None] + np.arange(36)].reshape(N, 6, 6)
    np.testing.assert_allclose(quadratic, np.einsum("nru,nuv,nrv->nr", J, blocks, J), rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(scaled, J * row_scale[:, :, None] * column_scale[column_index][:, None, :], rtol=1e-15)
    expected = np.zeros((30, 6, 3))
    np.add.at(expected, out_index, -np.einsum("nuk,nkv->nuv", blocks, Yq[b_index % 90]))
    np.testing.assert_allclose(strided, expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("kind", KINDS)
def test_group_normal_equations(monkeypatch, kind):
    """The fused pass splits each of its output arrays by its own blocks."""
    m, dims, d = 2, (6, 3), 3
    r = rng.standard_normal((N, m))
    J = [rng.standard_normal((N, m, k)) for k in dims]
    nodes = [indices(kind, N, 12), rng.integers(0, 5, N)]
    slots = [indices(kind, N, 9), rng.integers(0, 4, N), indices("uniform", N, 7)]
    pairs_ab = [(0, 0), (1, 1), (0, 1)]
    je = rng.standard_normal((N, m, d))
    points = indices(kind, N, 700)
    incidences = [np.arange(N), rng.permutation(N)]

    def compute():
        b = [np.zeros((12, 6)), np.zeros((5, 3))]
        U = [np.zeros((9, 6, 6)), np.zeros((4, 3, 3)), np.zeros((7, 6, 3))]
        V, b_e = np.zeros((700, d, d)), np.zeros((700, d))
        W = [np.zeros((N, 6, d)), np.zeros((N, 3, d))]
        kernels.group_normal_equations(r, list(zip(J, nodes, b)), [(a, c, s, u) for (a, c), s, u in zip(pairs_ab, slots, U)],
                                       (je, points, V, b_e, list(zip(incidences, W))))
        return [*b, *U, V, b_e, *W]

    results = on_threads(monkeypatch, compute)
    assert_bit_identical(results)
    got = results[0]
    expected_V = np.zeros((700, d, d))
    np.add.at(expected_V, points, np.einsum("nmp,nmq->npq", je, je))
    np.testing.assert_allclose(got[5], expected_V, rtol=1e-12, atol=1e-12)
    expected_U = np.zeros((7, 6, 3))
    np.add.at(expected_U, slots[2], np.einsum("nmp,nmq->npq", J[0], J[1]))
    np.testing.assert_allclose(got[4], expected_U, rtol=1e-12, atol=1e-12)


def test_generated_residual_code(monkeypatch):
    x, y = ca.SX.sym("x", 3), ca.SX.sym("y", 2)
    expression = ca.vertcat(ca.sin(x[0]) * y[1], ca.exp(x[1] * y[0]) + x[2] ** 3)
    batch = BatchFunction(ca.Function("threads_test", [x, y], [expression, ca.densify(ca.jacobian(expression, x))]))
    if batch.backend != "c":
        pytest.skip("the generated code is not compiled here")
    X, Y = rng.standard_normal((N, 3)), rng.standard_normal((40, 2))
    rows = rng.integers(0, 40, N)
    results = on_threads(monkeypatch, lambda: batch(X, Y, rows=[None, rows]))
    assert_bit_identical(results)
    vm = BatchFunction(batch.function, backend="vm")(X, Y[rows])
    for got, want in zip(results[0], vm):
        np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-14)


def test_intersection_sums(monkeypatch):
    from frame import intersection_kernel

    if intersection_kernel._kernel("linearize") is None:
        pytest.skip("no compiled intersection")
    n, n_points = N, 900
    pi = indices("lopsided", n, n_points)
    m = rng.standard_normal((9, n))
    c, xr, f = rng.standard_normal((3, n)), rng.standard_normal((2, n)), rng.uniform(50, 150, n)
    xyz = rng.standard_normal((3, n_points))
    w, xy, pp = rng.random((2, n)), rng.standard_normal((2, n)), rng.standard_normal((2, n))

    def compute():
        behind, normal, rhs, length, v = intersection_kernel.linearize(pi, xyz, m, c, f, w, xy, pp)
        n_lin, t_lin, d = intersection_kernel.linear_sums(pi, n_points, m, c, xr, f)
        return behind, normal, rhs, length, np.where(behind, 0.0, v), n_lin, t_lin, d

    assert_bit_identical(on_threads(monkeypatch, compute))


def test_ground_to_image_search(monkeypatch):
    from pushbroom.linescan import line_image_model
    from pushbroom.linescan.bundle import build_linescan_bundle
    from pushbroom.simulate.ads_block import AdsBlockSpec, simulate_ads_block
    from pushbroom.linesensor.ground_to_image import compiled_available

    if not compiled_available():
        pytest.skip("no compiled search")
    sim = simulate_ads_block(AdsBlockSpec(strips=1, length_m=600.0, tie_spacing_m=150.0, check_points=4, seed=3))
    bundle = build_linescan_bundle(sim.block)
    image = line_image_model(sim.block.sensors["ads"], "F27", sim.block.strips[0].images["S1_F27"][1],
                             bundle.model.trajectory(0))
    # on the strip, and beyond its ends (no root: outside in time)
    xyz = np.column_stack([rng.uniform(-600, 1200, 3000), rng.uniform(-900, 900, 3000), rng.uniform(270, 330, 3000)])
    results = on_threads(monkeypatch, lambda: (lambda r: (r.col, r.row, r.status))(image.project(xyz, compiled=True)))
    assert_bit_identical(results)
    assert 0.3 < np.mean(results[0][2] == 0) < 1.0


def test_the_setting_is_validated(monkeypatch):
    monkeypatch.delenv("PUSHBROOM_THREADS", raising=False)
    assert native.thread_count() == native.available_cores() >= 1
    monkeypatch.setenv("PUSHBROOM_THREADS", " 3 ")
    assert native.thread_count() == 3
    for bad in ("0", "-1", "two", "1.5", "\u0662"):
        monkeypatch.setenv("PUSHBROOM_THREADS", bad)
        with pytest.raises(InputError, match="PUSHBROOM_THREADS must be a whole number of threads >= 1, found"):
            native.thread_count()


def test_a_bundle_adjustment_is_the_same_on_one_and_two_threads(monkeypatch):
    """A whole solve (Jacobians, normal equations, Schur complement, back-substitution) to the last bit."""
    from frame.bal import simulate_bal
    from pushbroom.commands.bal import solve_bal

    _, start = simulate_bal(n_cameras=8, n_points=500, seed=3, noise_px=0.5)  # 4,000 observations

    def compute():
        result = solve_bal(start, max_iterations=6)
        return [result["cameras_solution"], result["points_solution"], np.array([result["final_cost"]])]

    results = []
    for count in ("1", "2"):
        monkeypatch.setenv("PUSHBROOM_THREADS", count)
        results.append(compute())
    assert_bit_identical(results)


@pytest.mark.parametrize("given, expected", [(None, "passive"), ("active", "active")])
def test_waiting_threads_sleep_unless_the_user_says_otherwise(given, expected):
    """Loading the kernels sets OMP_WAIT_POLICY=passive in a process that has none (spinning waiters
    slow a busy machine down), and keeps the user's own setting."""
    import os
    import subprocess
    import sys

    env = {key: value for key, value in os.environ.items() if key != "OMP_WAIT_POLICY"}
    if given is not None:
        env["OMP_WAIT_POLICY"] = given
    code = ("import os; import numpy as np; from frame.adjustment import kernels; "
            "kernels.gram_scatter(np.ones((4, 2, 3)), np.ones((4, 2, 3)), np.zeros(4, int), np.zeros((1, 3, 3))); "
            "print(os.environ.get('OMP_WAIT_POLICY'))")
    shown = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert shown.returncode == 0, shown.stderr
    assert shown.stdout.strip() == expected
