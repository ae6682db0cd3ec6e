"""Correlated observations: covariance blocks per observation against a plain dense adjustment.

A small frame block (6 images, about 40 points) with control points given a full 3 x 3
covariance and GNSS positions with correlated components is solved by the core (whitening by
the Cholesky factors of the blocks, Schur complement, sparse factorisation) and by a dense
Gauss-Newton written here from the textbook: the kinds' raw Jacobians A and residuals, the full
weight matrix P = C^-1 (block diagonal, zero rows for components without an observation),

    A^T P A dx = -A^T P v,    Q_xx = (A^T P A)^-1,    sigma0^2 = v^T P v / (n - u),
    R = I - A Q_xx A^T P,     r_i = R_ii,    w_i = (P v)_i / sqrt((P - P A Q_xx A^T P)_ii).

Solution, sigma0, parameter cofactors, redundancy numbers and w-tests must agree to 1e-8.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from frame.adjustment import kernels
from frame.adjustment.covariance import cofactors
from frame.adjustment.noise import correlated_noise, lower_triangular_inverse
from frame.adjustment.priors import euclidean_prior_kind
from frame.adjustment.problem import ResidualGroup
from frame.adjustment.reliability import observation_tests, redundancy_numbers, w_statistics
from frame.adjustment.robust import RobustWeighting
from frame.adjustment.solver import SolverOptions, robust_weights
from frame.bundle import BundleOptions, adjust_block, build_bundle, solve_and_snoop
from frame.errors import InputError

SPEC = dict(strips=2, images_per_strip=3, points_per_image=14, control_points=5, check_points=1)
rng = np.random.default_rng(7)


def _spd(n, m, scale, rng):
    """n random symmetric positive definite (m, m) blocks with standard deviations ~ scale."""
    a = rng.standard_normal((n, m, m))
    correlation = a @ a.transpose(0, 2, 1) + 0.5 * np.eye(m)
    d = 1.0 / np.sqrt(np.einsum("nii->ni", correlation))
    correlation *= d[:, :, None] * d[:, None, :]
    sigma = scale * rng.uniform(0.6, 1.4, (n, m))
    return correlation * sigma[:, :, None] * sigma[:, None, :]


def correlated_block(block, seed=3):
    """The block with a full covariance for every control point and correlated GNSS positions."""
    rng = np.random.default_rng(seed)
    gp = block.ground_points
    covariance = np.full((len(gp), 3, 3), np.nan)
    control = np.flatnonzero(gp.role == "control")
    covariance[control] = _spd(len(control), 3, 0.03, rng)
    sigma = gp.sigma.copy()
    sigma[control] = np.sqrt(np.einsum("nii->ni", covariance[control]))
    images = block.images
    position_covariance = _spd(len(images), 3, 0.05, rng)
    position_covariance[0] = np.nan  # one image keeps its uncorrelated sigmas
    position_sigma = images.position_sigma.copy()
    position_sigma[1:] = np.sqrt(np.einsum("nii->ni", position_covariance[1:]))
    return replace(block, ground_points=replace(gp, sigma=sigma, covariance=covariance),
                   images=replace(images, position_sigma=position_sigma, position_covariance=position_covariance))


@pytest.fixture(scope="module")
def block(tmp_path_factory):
    from pushbroom.project.reader import read_project
    from pushbroom.simulate.frame_block import FrameBlockSpec, simulate_frame_block

    out = tmp_path_factory.mktemp("correlated")
    simulate_frame_block(FrameBlockSpec(**SPEC), out)
    return correlated_block(read_project(out))


# -- the dense reference ------------------------------------------------------------------------

def _columns(problem):
    """Dense column of every free tangent coordinate: {set name: (blocks, k) array of column or -1}."""
    layout, start = {}, 0
    for name, pset in problem.parameter_sets.items():
        cols = np.full(pset.free.shape, -1)
        free = np.flatnonzero(pset.free.ravel())
        cols.ravel()[free] = start + np.arange(len(free))
        start += len(free)
        layout[name] = cols
    return layout, start


def _weight_blocks(group):
    """P = C^-1 per observation (n, m, m) over the observed components, zero elsewhere and when inactive."""
    n, m = group.sigma.shape
    cov = group.covariance if group.correlated else np.einsum("ni,ij->nij", group.sigma**2, np.eye(m))
    P = np.zeros((n, m, m))
    for j in range(n):  # the reference may loop: it is written for clarity, not speed
        seen = np.flatnonzero(np.isfinite(np.diag(cov[j])))
        if group.active[j] and len(seen):
            P[j][np.ix_(seen, seen)] = np.linalg.inv(cov[j][np.ix_(seen, seen)])
    return P


def dense_linear_system(problem):
    """A (rows, u), v (rows,), block-diagonal P (rows, rows), per-group row slices."""
    layout, u = _columns(problem)
    blocks_a, blocks_v, weights, slices, start = [], [], [], [], 0
    for group in problem.residual_groups:
        raw, jac = group.evaluate(problem)
        n, m = raw.shape
        a = np.zeros((n * m, u))
        rows = np.arange(n * m).reshape(n, m)
        for name, index, j in zip(group.parameter_sets, group.indices, jac):
            cols = layout[name][index]  # (n, k)
            for k in range(cols.shape[1]):
                ok = cols[:, k] >= 0
                np.add.at(a, (rows[ok].ravel(), np.repeat(cols[ok, k], m)), j[ok, :, k].ravel())
        blocks_a.append(a)
        blocks_v.append(raw.ravel())
        weights.append(_weight_blocks(group))
        slices.append(slice(start, start + n * m))
        start += n * m
    A, v = np.vstack(blocks_a), np.concatenate(blocks_v)
    P = np.zeros((start, start))
    for s, w in zip(slices, weights):
        n, m, _ = w.shape
        for j in range(n):
            P[s.start + j * m: s.start + (j + 1) * m, s.start + j * m: s.start + (j + 1) * m] = w[j]
    return A, v, P, slices, layout


def dense_gauss_newton(problem, iterations=30):
    """Solve ``problem`` in place by dense Gauss-Newton; returns :func:`dense_statistics` at the solution."""
    for _ in range(iterations):
        A, v, P, slices, layout = dense_linear_system(problem)
        N = A.T @ P @ A
        dx = np.linalg.solve(N, -A.T @ P @ v)
        for name, pset in problem.parameter_sets.items():
            cols = layout[name]
            step = np.where(cols >= 0, dx[np.maximum(cols, 0)], 0.0)
            pset.values = pset.manifold.plus(pset.values, step)
        if np.max(np.abs(dx)) < 1e-13:
            break
    return dense_statistics(problem)


def dense_statistics(problem):
    """Cofactors, sigma0, redundancy numbers and w-tests of ``problem`` at its current values."""
    A, v, P, slices, layout = dense_linear_system(problem)
    Q = np.linalg.inv(A.T @ P @ A)
    weighted_rows = int(np.sum(np.einsum("ii->i", P) > 0))
    sigma0 = float(np.sqrt(v @ P @ v / (weighted_rows - A.shape[1])))
    R = np.eye(len(v)) - A @ Q @ A.T @ P
    pqp = P - P @ A @ Q @ A.T @ P
    with np.errstate(divide="ignore", invalid="ignore"):
        w = (P @ v) / np.sqrt(np.diag(pqp))
    weighted = np.einsum("ii->i", P) > 0
    # The w-test needs a controlled component: (P Q_vv P)_ii above 1e-6 P_ii (r_i > 1e-6 uncorrelated).
    controlled = weighted & (np.diag(pqp) > 1e-6 * np.einsum("ii->i", P))
    return {"Q": Q, "sigma0": sigma0, "r": np.diag(R), "w": w, "slices": slices, "layout": layout,
            "weighted": weighted, "controlled": controlled}


def _tangent_difference(pset, other):
    """Tangent difference (n, k) of two values of one set: positions and Euclidean values subtracted,
    rotations (PositionRotation) as the rotation vector of M_a M_b^T."""
    from frame.adjustment.manifolds import PositionRotation
    from scipy.spatial.transform import Rotation

    if not isinstance(pset.manifold, PositionRotation):
        return pset.values - other.values
    a, b = pset.values[:, 3:].reshape(-1, 3, 3), other.values[:, 3:].reshape(-1, 3, 3)
    return np.hstack([pset.values[:, :3] - other.values[:, :3], Rotation.from_matrix(a @ b.transpose(0, 2, 1)).as_rotvec()])


def _solve_core(block):
    bundle = build_bundle(block)
    options = BundleOptions(solver=SolverOptions(function_tolerance=1e-15, step_tolerance=1e-15, max_iterations=100))
    structure, summary, _, redundancy, lin, sigma0, _ = solve_and_snoop(
        bundle.problem, options, bundle.assembly.image_group_indices())
    return bundle, structure, lin, sigma0, cofactors(structure, lin, "scipy")


# -- tests --------------------------------------------------------------------------------------

def test_the_block_carries_covariance_blocks_for_control_and_gnss(block):
    problem = build_bundle(block).problem
    control, eo = problem.group("control_points"), problem.group("eo_observations")
    assert control.correlated and eo.correlated and not problem.group("image_points").correlated
    assert control.covariance.shape == (int(np.sum(block.ground_points.role == "control")), 3, 3)
    assert eo.covariance.shape == (len(block.images), 6, 6)
    # The pose prior: position block as given, attitude block diagonal, no position-attitude terms.
    np.testing.assert_allclose(eo.covariance[1:, :3, :3], block.images.position_covariance[1:], rtol=1e-15)
    np.testing.assert_array_equal(eo.covariance[:, :3, 3:], 0.0)
    np.testing.assert_allclose(np.einsum("nii->ni", eo.covariance[:, 3:, 3:]), block.images.opk_sigma_rad**2)
    np.testing.assert_array_equal(eo.covariance[0, :3, :3], np.diag(block.images.position_sigma[0] ** 2))


@pytest.mark.parametrize("path", [
    pytest.param("compiled", marks=pytest.mark.skipif(not kernels.available(), reason="no C compiler")), "numpy"])
def test_core_equals_a_dense_gauss_newton_with_the_full_weight_matrix(block, path, monkeypatch):
    if path == "numpy":
        monkeypatch.setenv("PUSHBROOM_NO_CODEGEN", "1")
        assert not kernels.available()
    bundle, structure, lin, sigma0, q = _solve_core(block)
    problem = bundle.problem
    reference_problem = build_bundle(block).problem
    ref = dense_gauss_newton(reference_problem)

    # Solution: every free tangent coordinate, relative to its posterior standard deviation.
    layout = ref["layout"]
    sigma_all = np.sqrt(np.diag(ref["Q"]))
    for name, pset in problem.parameter_sets.items():
        difference = _tangent_difference(pset, reference_problem.parameter_sets[name])
        cols = layout[name]
        free = cols >= 0
        assert np.max(np.abs(difference[free]) / sigma_all[cols[free]], initial=0.0) < 1e-8, name

    assert sigma0 == pytest.approx(ref["sigma0"], rel=1e-8)
    # The statistics at the core's own solution: the two solutions agree to a few 1e-9 sigma, and
    # the w-test of a component with a redundancy number of 1e-5 amplifies that by 1/sqrt(r).
    ref = {**dense_statistics(problem), "layout": layout}

    # Cofactors: reduced block and point blocks against the dense inverse.
    Q = ref["Q"]
    for name in ("eo",):
        s = structure.set_index[name]
        cols = layout[name]
        free = cols >= 0
        k = cols.shape[1]
        rows = structure.node_offsets(s, np.arange(len(cols)))[:, None] + np.arange(k)
        got = q.reduced_submatrix(rows[free])
        want = Q[np.ix_(cols[free], cols[free])]
        np.testing.assert_allclose(got, want, rtol=1e-8, atol=1e-8 * np.abs(want).max())
    cols = layout["points"]
    free_points = np.all(cols >= 0, axis=1)
    want = Q[cols[free_points][:, :, None], cols[free_points][:, None, :]]
    np.testing.assert_allclose(q.points[free_points], want, rtol=1e-8, atol=1e-8 * np.abs(want).max())

    # Redundancy numbers and w-tests of every group, correlated or not.
    for g, group in enumerate(problem.residual_groups):
        r, w = observation_tests(structure, lin, q, g)[:2]
        rows = ref["slices"][g]
        weighted = ref["weighted"][rows].reshape(r.shape)
        np.testing.assert_allclose(r[weighted], ref["r"][rows].reshape(r.shape)[weighted], rtol=1e-8, atol=1e-10)
        np.testing.assert_array_equal(r[~weighted], 0.0)
        want_w = ref["w"][rows].reshape(w.shape)
        controlled = ref["controlled"][rows].reshape(w.shape)
        np.testing.assert_allclose(w[controlled], want_w[controlled], rtol=1e-8, atol=1e-8)
        assert np.all(np.isnan(w[~controlled]))
    total = sum(np.sum(observation_tests(structure, lin, q, g)[0]) for g in range(len(problem.residual_groups)))
    assert total == pytest.approx(ref["weighted"].sum() - Q.shape[0], rel=1e-9)  # sum r_i = redundancy


def test_the_correlations_change_the_solution(block):
    """Guard: the covariances are not a no-op (the same block with their diagonals only differs)."""
    bundle, *_ = _solve_core(block)
    plain = replace(block, ground_points=replace(block.ground_points, covariance=None),
                    images=replace(block.images, position_covariance=None))
    other, *_ = _solve_core(plain)
    assert not other.problem.group("control_points").correlated
    shift = np.abs(bundle.problem.parameter_sets["points"].values - other.problem.parameter_sets["points"].values)
    assert shift.max() > 1e-4  # metres: well above the solver's precision


def test_adjust_block_accepts_the_correlated_block(block):
    result = adjust_block(block)
    assert result.converged and np.isfinite(result.sigma0) and 0.5 < result.sigma0 < 1.5
    assert np.all(np.isfinite(result.points_sigma[np.isin(result.bundle.point_role, ["control", "tie"])]))


def test_uncorrelated_blocks_take_the_diagonal_path_and_match_it():
    """Diagonal covariance blocks give the numbers of per-row sigmas (to roundoff), and a
    covariance without correlations is not turned into one (the diagonal path, unchanged)."""
    sigma = rng.uniform(0.5, 2.0, (20, 3))
    noise = correlated_noise(np.einsum("ni,ij->nij", sigma**2, np.eye(3)), 20, 3, "g")
    np.testing.assert_allclose(noise.whitening, np.einsum("ni,ij->nij", 1.0 / sigma, np.eye(3)), rtol=1e-15)
    from frame.components import prior_covariance

    given = np.einsum("ni,ij->nij", sigma**2, np.eye(3))
    assert prior_covariance(sigma, given, [f"p{i}" for i in range(20)], "ground point") is None


# -- the noise model ----------------------------------------------------------------------------

def test_whitening_inverts_the_covariance_and_skips_unobserved_components():
    cov = _spd(50, 4, 2.0, rng)
    cov[7, 2, :] = cov[7, :, 2] = 0.0
    cov[7, 2, 2] = np.inf  # one component without an observation
    noise = correlated_noise(cov, 50, 4, "g")
    observed = np.ones((50, 4), bool)
    observed[7, 2] = False
    for j in (0, 7, 49):
        seen = np.flatnonzero(observed[j])
        inverse = np.linalg.inv(cov[j][np.ix_(seen, seen)])
        np.testing.assert_allclose(noise.weight[j][np.ix_(seen, seen)], inverse, rtol=1e-12, atol=1e-14)
    assert np.all(noise.whitening[7, 2] == 0) and np.all(noise.weight[7, 2] == 0) and np.isinf(noise.sigma[7, 2])
    np.testing.assert_allclose(noise.cholesky @ noise.cholesky.transpose(0, 2, 1),
                               np.where(np.isfinite(cov), cov, 1.0), rtol=1e-12, atol=1e-14)
    lower = np.linalg.cholesky(cov[:3])
    np.testing.assert_allclose(lower_triangular_inverse(lower) @ lower, np.broadcast_to(np.eye(4), (3, 4, 4)),
                               atol=1e-13)


@pytest.mark.parametrize("damage, message", [
    (lambda c: c.__setitem__((4, 0, 1), c[4, 0, 1] + 1.0), r"observation 4 \(point p4\): expected a symmetric"),
    (lambda c: c.__setitem__((5, slice(None), slice(None)), np.diag([1.0, -1.0, 1.0])),
     r"observation 5 \(point p5\): expected a positive definite covariance"),
    (lambda c: c.__setitem__((6, 1, 1), np.inf), r"observation 6 \(point p6\): a component without an observation"),
    (lambda c: c.__setitem__((2, 0, 0), np.nan), r"observation 2 \(point p2\): expected finite covariance entries"),
])
def test_bad_covariance_blocks_are_refused_naming_the_group_and_the_observation(damage, message):
    cov = _spd(8, 3, 1.0, rng)
    damage(cov)
    with pytest.raises(InputError, match="residual group 'control_points', " + message):
        ResidualGroup("control_points", euclidean_prior_kind(3), ["points"], [np.arange(8)], np.zeros((8, 3)),
                      covariance=cov, labels={"point": [f"p{i}" for i in range(8)]})


def test_sigma_and_covariance_together_are_refused():
    with pytest.raises(InputError, match="give sigma or covariance, not both"):
        ResidualGroup("g", euclidean_prior_kind(3), ["x"], [np.arange(2)], np.zeros((2, 3)), 1.0,
                      covariance=np.eye(3))


def test_prior_covariance_refuses_inconsistent_blocks_by_name():
    from frame.components import prior_covariance

    prior = np.array([[0.02, 0.02, np.inf], [0.02, 0.02, 0.03]])
    given = np.full((2, 3, 3), np.nan)
    given[1] = [[4e-4, 1e-4, 0.0], [1e-4, 4e-4, 0.0], [0.0, 0.0, 9e-4]]
    out = prior_covariance(prior, given, ["a", "b"], "ground point")
    np.testing.assert_allclose(out[1], given[1])
    np.testing.assert_allclose(out[0], np.diag([4e-4, 4e-4, np.inf]))
    bad = given.copy()
    bad[1, 0, 0] = 5e-4
    with pytest.raises(InputError, match=r"ground point b: the covariance gives the variance 0.0005 m\^2 for X"):
        prior_covariance(prior, bad, ["a", "b"], "ground point")
    bad = given.copy()
    bad[0] = [[4e-4, 0.0, 1e-5], [0.0, 4e-4, 0.0], [1e-5, 0.0, 1.0]]
    with pytest.raises(InputError, match="ground point a: Z has no observation .* correlates X with Z"):
        prior_covariance(prior, bad, ["a", "b"], "ground point")


def test_a_robust_weight_applies_to_a_correlated_observation_as_a_whole():
    """One weight per observation, from its Mahalanobis norm sqrt(v^T C^-1 v / m)."""
    cov = _spd(30, 3, 0.5, rng)
    group = ResidualGroup("g", euclidean_prior_kind(3), ["x"], [np.arange(30)], np.zeros((30, 3)), covariance=cov,
                          robust=True)
    raw = rng.standard_normal((30, 3))
    mahalanobis = np.sqrt(np.einsum("ni,nij,nj->n", raw, np.linalg.inv(cov), raw) / 3)
    np.testing.assert_allclose(np.sqrt(np.mean(group.standardized(raw) ** 2, axis=1)), mahalanobis, rtol=1e-12)

    class _Lin:
        raw_residuals = [raw]

    class _Problem:
        residual_groups = [group]

    (weights,) = robust_weights(_Problem, _Lin, RobustWeighting("huber", k=1.0))
    np.testing.assert_allclose(weights, np.minimum(1.0, 1.0 / mahalanobis), rtol=1e-12)


def test_the_diagonal_statistics_are_the_shortcut_of_the_general_ones(block):
    """For an uncorrelated group observation_tests is redundancy_numbers and w_statistics exactly."""
    bundle, structure, lin, _, q = _solve_core(block)
    g = [x.name for x in bundle.problem.residual_groups].index("image_points")
    r, w = observation_tests(structure, lin, q, g)[:2]
    np.testing.assert_array_equal(r, redundancy_numbers(structure, lin, q, g))
    np.testing.assert_array_equal(w, w_statistics(lin.raw_residuals[g], bundle.problem.residual_groups[g].sigma, r))


def test_the_linearization_whitens_a_correlated_group_with_its_activity_and_robust_weights(monkeypatch):
    """r_w = sqrt(p) W r and J_w = sqrt(p) W J per observation, 0 for inactive ones, fixed columns 0."""
    from frame.adjustment.manifolds import Euclidean
    from frame.adjustment.normal_equations import Linearization, NormalEquationStructure
    from frame.adjustment.problem import ParameterSet, Problem

    for path in ("compiled", "numpy"):
        if path == "numpy":
            monkeypatch.setenv("PUSHBROOM_NO_CODEGEN", "1")
        elif not kernels.available():
            continue
        n = 12
        problem = Problem()
        free = np.ones((4, 3), bool)
        free[1, 2] = False
        problem.add_parameter_set(ParameterSet("x", Euclidean(3), rng.standard_normal((4, 3)), free))
        cov = _spd(n, 3, 0.2, rng)
        index = rng.integers(0, 4, n)
        observed = rng.standard_normal((n, 3))
        group = problem.add_residual_group(ResidualGroup("g", euclidean_prior_kind(3), ["x"], [index], observed,
                                                         covariance=cov, robust=True))
        group.active[3] = False
        p = rng.uniform(0.1, 1.0, n)
        lin = Linearization(NormalEquationStructure(problem), weights=[p])
        raw = problem.parameter_sets["x"].values[index] - observed
        whitening = np.linalg.inv(np.linalg.cholesky(cov))
        factor = np.sqrt(p) * group.active
        np.testing.assert_allclose(lin.residuals[0], np.einsum("nij,nj->ni", whitening, raw) * factor[:, None],
                                   rtol=1e-12, atol=1e-14)
        jacobian = whitening * factor[:, None, None] * free[index][:, None, :]
        np.testing.assert_allclose(lin.jacobians[0][0], jacobian, rtol=1e-12, atol=1e-14)
        assert lin.cost() == pytest.approx(0.5 * np.sum(p * group.active * np.einsum(
            "ni,nij,nj->n", raw, np.linalg.inv(cov), raw)), rel=1e-12)
