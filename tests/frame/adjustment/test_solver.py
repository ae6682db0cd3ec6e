"""Levenberg-Marquardt over the reduced normal equations, on simulated blocks with known truth."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from frame.adjustment.covariance import cofactors
from frame.adjustment.linear_solvers import available_backends, factorize
from frame.adjustment.normal_equations import Linearization, NormalEquationStructure, ReducedSystem
from frame.adjustment.robust import RobustWeighting
from frame.adjustment.solver import SolverOptions, solve
from frame.bundle import build_bundle
from frame.errors import InputError, NotSolvableError
from frame.rotation import rotation_matrix, rotvec_from_rotation

#: 15 images, ~200 points: enough coordinates for the statistics of normalised errors.
SOLVER_BLOCK = dict(strips=3, images_per_strip=5, points_per_image=60, control_points=6, check_points=4, seed=11)
#: No control points and free EO without observations: a 7-parameter datum defect.
DEFICIENT_BLOCK = dict(strips=2, images_per_strip=4, points_per_image=30, control_points=0, check_points=2, gnss_imu=False)

HAVE_CHOLESPY = "cholespy" in available_backends()
HAVE_CHOLMOD = "cholmod" in available_backends()
BACKENDS = [
    "scipy",
    pytest.param("cholespy", marks=pytest.mark.skipif(not HAVE_CHOLESPY, reason="cholespy (extra 'fast') not installed")),
    pytest.param("cholmod", marks=pytest.mark.skipif(not HAVE_CHOLMOD, reason="cvxopt (extra 'fast') not installed")),
]


def _values(problem):
    return {name: p.values.copy() for name, p in problem.parameter_sets.items()}


@pytest.mark.parametrize("other", [b for b in BACKENDS if b != "scipy"])
def test_the_solution_does_not_depend_on_the_linear_solver(simulated, other):
    _, block = simulated(**SOLVER_BLOCK, gnss_imu=False)
    results = {}
    for backend in ("scipy", other):
        bundle = build_bundle(block)
        summary = solve(bundle.problem, SolverOptions(linear_solver=backend))
        assert summary.converged, summary.message
        results[backend] = (summary, _values(bundle.problem))
    (s_a, v_a), (s_b, v_b) = results["scipy"], results[other]
    assert s_a.final_cost == pytest.approx(s_b.final_cost, rel=1e-9)
    np.testing.assert_allclose(v_a["points"], v_b["points"], rtol=0, atol=1e-7)  # metres
    np.testing.assert_allclose(v_a["eo"][:, 0:3], v_b["eo"][:, 0:3], rtol=0, atol=1e-7)
    np.testing.assert_allclose(v_a["eo"][:, 3:12], v_b["eo"][:, 3:12], rtol=0, atol=1e-11)


@pytest.mark.parametrize("gnss_imu", [True, False], ids=["gnss_imu", "approximate_eo"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_converges_quickly_and_recovers_the_truth_within_the_predicted_sigmas(simulated, gnss_imu, backend):
    truth, block = simulated(**SOLVER_BLOCK, gnss_imu=gnss_imu)
    bundle = build_bundle(block)
    problem = bundle.problem
    structure = NormalEquationStructure(problem)
    summary = solve(problem, SolverOptions(linear_solver=backend), structure)
    assert summary.converged, summary.message
    assert summary.iterations <= 6
    assert summary.final_cost < summary.initial_cost
    assert np.all(np.diff(summary.cost_history) <= 0)  # LM never accepts an increase

    lin = Linearization(structure)
    redundancy = sum(int(np.sum(np.isfinite(g.sigma))) for g in problem.residual_groups) - sum(
        int(p.free.sum()) for p in problem.parameter_sets.values()
    )
    sigma0 = np.sqrt(2.0 * lin.cost() / redundancy)
    assert 0.85 < sigma0 < 1.15  # the simulated noise has exactly the a priori sigmas

    # Errors against truth, normalised by the a posteriori sigmas (a priori sigma0 = 1).
    q = cofactors(structure, lin, backend)
    point_of = {p: i for i, p in enumerate(truth.point_ids)}
    true_xyz = truth.point_xyz_true[[point_of[p] for p in bundle.point_ids]]
    points = problem.parameter_sets["points"]
    z_points = (points.values - true_xyz) / np.sqrt(np.einsum("nii->ni", q.points))

    image_of = {p: i for i, p in enumerate(truth.image_ids)}
    order = [image_of[i] for i in problem.parameter_sets["eo"].ids]
    eo = problem.parameter_sets["eo"]
    m_true = rotation_matrix(*truth.opk_true_rad[order].T)
    # Tangent error: M_est = exp([e]x) M_true.
    error = np.hstack([eo.values[:, 0:3] - truth.position_true[order], rotvec_from_rotation(eo.values[:, 3:12].reshape(-1, 3, 3) @ m_true.transpose(0, 2, 1))])
    tangent = q.reduced_block(structure.set_index["eo"], np.arange(len(eo)))
    z_eo = error / np.sqrt(np.einsum("nii->ni", tangent))
    for z in (z_points.ravel(), z_eo.ravel()):
        assert np.all(np.isfinite(z))
        assert np.max(np.abs(z)) < 5.0

    # The errors of one block are correlated (a datum held by a few control points moves all of
    # them together), so the test of the predicted precision uses the full EO covariance:
    # e^T Q^-1 e is chi-square with 6 n_images degrees of freedom.
    eo_slice = slice(structure.set_offset[structure.set_index["eo"]], structure.set_offset[structure.set_index["eo"] + 1])
    q_eo = q.reduced_submatrix(np.arange(structure.n_reduced)[eo_slice])
    e = error.ravel()
    chi2_per_dof = e @ np.linalg.solve(q_eo, e) / len(e)
    assert 0.6 < chi2_per_dof < 1.5  # 99.9 % interval for 90 degrees of freedom is 0.6-1.45
    if gnss_imu:  # with every image observed the point errors are nearly independent
        assert 0.6 < np.sqrt(np.mean(z_points**2)) < 1.4


def test_the_solution_is_a_stationary_point_of_the_cost(simulated):
    """At convergence the undamped Gauss-Newton step is negligible against the sigmas."""
    _, block = simulated(**SOLVER_BLOCK, gnss_imu=False)
    problem = build_bundle(block).problem
    structure = NormalEquationStructure(problem)
    solve(problem, SolverOptions(function_tolerance=1e-12), structure)
    lin = Linearization(structure)
    q = cofactors(structure, lin)
    dr, (de,), _ = ReducedSystem(structure, lin).solve(0.0, lambda m, check_rank=False: factorize(m))
    free = structure.reduced_free
    sigma_r = np.sqrt(q.reduced_diagonal())[free]
    assert np.max(np.abs(dr[free]) / sigma_r) < 1e-4
    sigma_p = np.sqrt(np.einsum("nii->ni", q.points))
    assert np.max(np.abs(de) / sigma_p) < 1e-4


def test_max_iterations_bounds_the_work(simulated):
    _, block = simulated(**SOLVER_BLOCK, gnss_imu=False)
    problem = build_bundle(block).problem
    summary = solve(problem, SolverOptions(max_iterations=1))
    assert summary.iterations == 1
    assert not summary.converged
    assert "maximum number of iterations" in summary.message


@pytest.mark.parametrize("images_per_strip", [4, 10], ids=["dense_spectrum", "sparse_spectrum"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_a_datum_defect_is_refused_by_the_rank_check(simulated, backend, images_per_strip):
    # 8 images (48 reduced unknowns): the defect is counted on the dense spectrum; 40 images
    # (240 unknowns) go through the sparse Lanczos and Rayleigh-Ritz route.
    _, block = simulated(**{**DEFICIENT_BLOCK, "images_per_strip": images_per_strip, "strips": 2 if images_per_strip == 4 else 4})
    bundle = build_bundle(block)  # check_datum (of frame.bundle) is bypassed on purpose
    with pytest.raises(NotSolvableError) as caught:
        solve(bundle.problem, SolverOptions(linear_solver=backend))
    message = str(caught.value)
    # A free network has a rank defect of 7 (3 shifts, 3 rotations, 1 scale): as many unknowns are named.
    assert "7 unknown(s) are not determined by the observations" in message
    assert "eo[" in message  # names unknowns by set and block id
    # Only the rank check refuses it: without it the scipy backend solves it into the damping.
    if backend == "scipy":
        solve(build_bundle(block).problem, SolverOptions(linear_solver="scipy", check_rank=False))


# --- the factorisation on its own ------------------------------------------------------------


def _spd_test_matrix(n=60, seed=4):
    """A sparse SPD matrix with diagonal scales from 1e-4 to 1e4 and a non-trivial fill ordering."""
    rng = np.random.default_rng(seed)
    a = sp.random(n, n, density=0.08, random_state=rng, data_rvs=rng.standard_normal)
    a = a @ a.T + sp.diags(rng.uniform(0.5, 2.0, n))
    scale = sp.diags(10.0 ** rng.uniform(-4, 4, n))
    return (scale @ a @ scale).tocsr()


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_regular_badly_scaled_matrix_passes_the_rank_check(backend):
    """The pivot check must compare each pivot with the diagonal of its own unknown."""
    matrix = _spd_test_matrix()
    factor = factorize(matrix, check_rank=True, backend=backend)
    rhs = np.random.default_rng(0).normal(size=(matrix.shape[0], 2))
    np.testing.assert_allclose(matrix @ factor.solve(rhs), rhs, rtol=0, atol=1e-8 * np.abs(rhs).max())


@pytest.mark.parametrize("seed", [4, 5, 6])
def test_a_singular_matrix_is_refused_naming_a_dependent_unknown(seed):
    matrix = _spd_test_matrix(seed=seed).toarray()
    n = len(matrix)
    j, k = 7, 41  # unknown k duplicates unknown j (times 3): a rank defect of one
    t = np.eye(n)
    t[k, j] = 3.0
    t[k, k] = 0.0
    singular = t @ matrix @ t.T
    assert np.linalg.matrix_rank(t) == n - 1  # so t M t^T has rank n - 1 exactly
    names = lambda column: f"x{column}"  # noqa: E731
    with pytest.raises(NotSolvableError, match=r"1 unknown\(s\)") as caught:
        factorize(sp.csr_matrix(singular), check_rank=True, backend="scipy", names=names)
    assert f"x{j}" in str(caught.value) or f"x{k}" in str(caught.value)


def test_an_unknown_backend_is_refused():
    with pytest.raises(ValueError, match="'umfpack'"):
        factorize(sp.identity(3, format="csr"), backend="umfpack")


# --- options ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "field, value",
    [
        ("max_iterations", 0),
        ("max_iterations", -3),
        ("max_iterations", 2.5),
        ("max_iterations", True),
        ("function_tolerance", 0.0),
        ("function_tolerance", -1e-8),
        ("function_tolerance", float("nan")),
        ("function_tolerance", "1e-8"),
        ("step_tolerance", float("inf")),
        ("step_tolerance", None),
        ("initial_damping", -1.0),
        ("linear_solver", "umfpack"),
        ("robust", "seed"),
    ],
)
def test_options_validate_names_the_field_and_the_value(field, value):
    options = SolverOptions(**{field: value})
    with pytest.raises(InputError) as caught:
        options.validate()
    message = str(caught.value)
    assert f"SolverOptions.{field}" in message
    assert repr(value) in message
    assert isinstance(caught.value, ValueError)  # also the built-in a caller would catch


def test_solve_validates_the_options_before_any_work(small_bundle):
    problem = small_bundle.problem
    before = _values(problem)
    with pytest.raises(InputError, match="SolverOptions.initial_damping"):
        solve(problem, SolverOptions(initial_damping=0.0))
    for name, value in before.items():
        np.testing.assert_array_equal(problem.parameter_sets[name].values, value)


def test_default_options_are_valid():
    SolverOptions().validate()
    SolverOptions(robust=RobustWeighting("huber"), linear_solver="scipy", max_iterations=np.int64(3)).validate()
