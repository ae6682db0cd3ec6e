"""The core's statistics of an adjustment against a dense reference written from the textbook.

Reference (``dense_linear_system`` of test_correlated_noise: the kinds' raw Jacobians A,
residuals v and the full block-diagonal weight matrix P = C^-1, robust weights p_i included):

    Q = (A^T P A)^-1 (the full inverse of the normal matrix),   s0^2 = v^T P v / (n - u),
    R = I - A Q A^T P,  r_i = R_ii,   P Q_vv P = P - P A Q A^T P,
    w_i = (P v)_i / sqrt((P Q_vv P)_ii),   nabla_i = delta0 / sqrt((P Q_vv P)_ii),
    delta0_bar_i = nabla_i sqrt((P A Q A^T P)_ii),   nabla x = Q A^T P e_i nabla_i,

and per observation group: the count, sum r_i, sum v_i (P v)_i and its ratio.  The statistics
(from the selected inversion of the reduced system's factor) must equal these to 1e-8 relative,
on an uncorrelated block (every backend, compiled kernels and numpy) and on a correlated one.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from frame.adjustment import kernels
from frame.adjustment.covariance import cofactors
from frame.adjustment.linear_solvers import available_backends
from frame.adjustment.normal_equations import Linearization, NormalEquationStructure
from frame.adjustment.reliability import DELTA0, noncentrality
from frame.adjustment.solver import SolverOptions, solve
from frame.adjustment.statistics import adjustment_statistics
from frame.bundle import build_bundle

from .conftest import SMALL_BLOCK
from .test_correlated_noise import block as correlated_block  # noqa: F401  (module fixture)
from .test_correlated_noise import dense_linear_system

PATHS = [
    pytest.param("compiled", marks=pytest.mark.skipif(not kernels.available(), reason="no C compiler")),
    "numpy",
]
RTOL = 1e-8


def _dense_reference(problem, weights=None):
    """Every statistic of the module docstring, dense, per group (row slices of the stacked system)."""
    A, v, P, slices, layout = dense_linear_system(problem)
    if weights is not None:  # robust weights: P_j <- p_j P_j for every observation j
        scale = np.ones(len(v))
        for s, group, p in zip(slices, problem.residual_groups, weights):
            if p is not None:
                scale[s] = np.repeat(p, group.kind.n_residual)
        P = np.sqrt(scale)[:, None] * P * np.sqrt(scale)[None, :]
    Q = np.linalg.inv(A.T @ P @ A)
    weighted = np.einsum("ii->i", P) > 0
    redundancy = int(weighted.sum()) - A.shape[1]
    vtpv = float(v @ P @ v)
    AQAP = A @ Q @ A.T @ P
    pqp = np.diag(P - P @ AQAP)
    pap = np.diag(P @ AQAP)
    controlled = weighted & (pqp > 1e-6 * np.einsum("ii->i", P))
    with np.errstate(divide="ignore", invalid="ignore"):
        mdb = np.where(controlled, DELTA0 / np.sqrt(pqp), np.nan)
        w = np.where(controlled, (P @ v) / np.sqrt(pqp), np.nan)
    # nabla x for every row: the columns of Q A^T P scaled by nabla_i.
    effect = (Q @ A.T @ P) * np.where(controlled, mdb, 0.0)[None, :]
    return {"Q": Q, "layout": layout, "slices": slices, "r": np.diag(np.eye(len(v)) - AQAP), "w": w, "mdb": mdb,
            "external": mdb * np.sqrt(np.clip(pap, 0, None)), "effect": effect, "controlled": controlled,
            "weighted": weighted, "redundancy": redundancy, "vtpv": vtpv, "contribution": v * (P @ v),
            "sigma0": np.sqrt(vtpv / redundancy)}


def _check(problem, structure, lin, stats, ref, check_w=True):
    """Every statistic of ``stats`` against the dense reference ``ref``."""
    assert stats.redundancy == ref["redundancy"]
    assert stats.sigma0 == pytest.approx(ref["sigma0"], rel=RTOL)
    layout, Q = ref["layout"], ref["Q"]
    s0 = stats.sigma0
    # Posterior sigmas and covariance blocks of every parameter set.
    for name, pset in problem.parameter_sets.items():
        cols = layout[name]
        free = cols >= 0
        cov = stats.covariance(name)
        for block in range(len(pset)):
            c = cols[block][free[block]]
            want = s0**2 * Q[np.ix_(c, c)]
            got = cov[block][np.ix_(free[block], free[block])]
            np.testing.assert_allclose(got, want, rtol=RTOL, atol=RTOL * np.abs(want).max(initial=0.0))
        np.testing.assert_array_equal(stats.sigmas(name)[~free], 0.0)
    total_r = 0.0
    for g, group in enumerate(problem.residual_groups):
        rows = ref["slices"][g]
        n, m = group.sigma.shape
        tests = stats.tests[group.name]
        weighted = ref["weighted"][rows].reshape(n, m)
        controlled = ref["controlled"][rows].reshape(n, m)
        np.testing.assert_allclose(tests.redundancy[weighted], ref["r"][rows].reshape(n, m)[weighted], rtol=RTOL,
                                   atol=1e-12)
        total_r += tests.redundancy.sum()
        for name in ("w", "mdb", "external") if check_w else ("external",):
            got, want = getattr(tests, name), ref[name][rows].reshape(n, m)
            np.testing.assert_allclose(got[controlled], want[controlled], rtol=RTOL, atol=1e-12, err_msg=name)
            assert np.all(np.isnan(got[~controlled])), name
        # The effect of nabla_i on the observation's point (the eliminated block it reads).
        if "points" in group.parameter_sets:
            point = group.indices[group.parameter_sets.index("points")]
            cols = layout["points"][point]  # (n, 3), -1 for fixed coordinates
            effect = ref["effect"][:, rows].reshape(-1, n, m)
            picked = np.where((cols >= 0)[:, :, None], effect[np.maximum(cols, 0).T, np.arange(n)[None, :]]
                              .transpose(1, 0, 2), 0.0)
            want = np.linalg.norm(picked, axis=1)
            np.testing.assert_allclose(tests.point_effect[controlled], want[controlled], rtol=RTOL,
                                       atol=1e-12 * want.max())
        else:
            assert tests.point_effect is None
        contribution = ref["contribution"][rows].reshape(n, m)
        for part in [s for s in stats.groups if s.residual_group == group.name]:
            cells = (part.rows[:, None], np.asarray(part.components)[None, :])
            assert part.count == int(weighted[cells].sum())
            assert part.redundancy == pytest.approx(ref["r"][rows].reshape(n, m)[cells][weighted[cells]].sum(), rel=RTOL)
            assert part.weighted_square_sum == pytest.approx(contribution[cells].sum(), rel=RTOL)
    assert total_r == pytest.approx(ref["redundancy"], rel=1e-9)  # sum r_i = n - u


def _solved(problem):
    structure = NormalEquationStructure(problem)
    solve(problem, SolverOptions(function_tolerance=1e-14), structure)
    return structure, Linearization(structure)


@pytest.mark.parametrize("backend", available_backends())
@pytest.mark.parametrize("path", PATHS)
def test_statistics_equal_the_dense_reference(simulated, dense, backend, path, monkeypatch):
    if path == "numpy":
        monkeypatch.setenv("PUSHBROOM_NO_CODEGEN", "1")
        assert not kernels.available()
    problem = dense.fix_some_coordinates(build_bundle(simulated(**SMALL_BLOCK)[1]).problem)
    structure, lin = _solved(problem)
    stats = adjustment_statistics(structure, lin, cofactors(structure, lin, backend))
    _check(problem, structure, lin, stats, _dense_reference(problem))
    labels = [g.label for g in stats.groups]
    assert labels == ["image points, camera dmc", "GNSS positions", "IMU attitudes", "control points"]
    image = stats.group("image points, camera dmc")
    assert 0.3 < image.redundancy_share < 0.9 and image.count == 2 * len(problem.group("image_points"))


def test_statistics_of_correlated_groups_equal_the_dense_reference(correlated_block):  # noqa: F811
    problem = build_bundle(correlated_block).problem
    structure, lin = _solved(problem)
    stats = adjustment_statistics(structure, lin, cofactors(structure, lin))
    _check(problem, structure, lin, stats, _dense_reference(problem))
    assert problem.group("eo_observations").correlated
    assert {"GNSS positions", "IMU attitudes"} <= {g.label for g in stats.groups}


def test_statistics_with_robust_weights_are_those_of_the_reweighted_problem(simulated):
    """Redundancy numbers, effects and sigmas use P <- p P; w and nabla keep the a priori sigma (snooping's w)."""
    problem = build_bundle(simulated(**SMALL_BLOCK)[1]).problem
    structure, _ = _solved(problem)
    g = [group.name for group in problem.residual_groups].index("image_points")
    weights = [None] * len(problem.residual_groups)
    weights[g] = np.random.default_rng(4).uniform(0.3, 1.0, len(problem.residual_groups[g]))
    lin = Linearization(structure, weights)
    stats = adjustment_statistics(structure, lin, cofactors(structure, lin), weights=weights)
    ref = _dense_reference(problem, weights)
    # The core's nabla_i = delta0 sigma_i / sqrt(r_i) keeps the a priori sigma, sqrt(p_i) times the
    # reweighted problem's delta0 / sqrt((P Q_vv P)_ii): so is its effect on the point.
    rows = ref["slices"][g]
    ref["effect"][:, rows] *= np.repeat(np.sqrt(weights[g]), 2)[None, :]
    _check(problem, structure, lin, stats, ref, check_w=False)
    tests, group = stats.tests["image_points"], problem.residual_groups[g]
    r = ref["r"][rows].reshape(tests.redundancy.shape)
    ok = ref["controlled"][rows].reshape(r.shape)
    assert ok.mean() > 0.9
    np.testing.assert_allclose(tests.w[ok], (lin.raw_residuals[g] / (group.sigma * np.sqrt(r)))[ok], rtol=RTOL)
    np.testing.assert_allclose(tests.mdb[ok], (DELTA0 * group.sigma / np.sqrt(r))[ok], rtol=RTOL)


def test_the_noncentrality_is_baardas_4_13():
    assert DELTA0 == pytest.approx(4.13, abs=0.005)  # alpha0 = 0.1 %, beta0 = 80 % (Baarda 1968)
    assert DELTA0 == pytest.approx(norm.isf(0.0005) + norm.ppf(0.8), rel=1e-12)
    assert noncentrality(0.05, 0.8) == pytest.approx(1.96 + 0.8416, abs=1e-3)


def test_sigma0_and_the_global_test(simulated):
    """s0 = sqrt(v^T P v / r) of a block whose sigmas are right: about 1, and the chi-square test passes."""
    problem = build_bundle(simulated(**SMALL_BLOCK)[1]).problem
    structure, lin = _solved(problem)
    stats = adjustment_statistics(structure, lin, None)
    assert stats.tests is None and stats.cofactor_blocks is None
    assert stats.sigma0 == pytest.approx(np.sqrt(2 * lin.cost() / stats.redundancy), rel=1e-12)
    assert 0.8 < stats.sigma0_ratio < 1.2
    test = stats.global_test()
    assert test["passed"] and test["lower"] < test["statistic"] < test["upper"]
    assert stats.redundancy == stats.observations - stats.unknowns
