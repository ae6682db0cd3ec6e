"""Empirical models: recovery of exact models, fit against an independent least squares,
posterior covariance, inverse round trips, Jacobians against finite differences, bad input."""

import numpy as np
import pytest

from frame.collinearity import project_to_focal_plane
from frame.errors import DegenerateGeometryError, InputError, NotSolvableError
from frame.rotation import rotation_matrix
from pushbroom.empirical import AffineModel, DLTModel, Poly2DModel, status
from pushbroom.empirical.affine import AffineForm
from pushbroom.empirical.dlt import DLTForm
from pushbroom.empirical.fitting import fit_kind
from pushbroom.empirical.intersection import intersect, intersection_kind
from pushbroom.empirical.poly2d import Poly2DForm


def frame_camera_points(n=40, seed=0, centre=(500.0, 500.0, 1500.0)):
    """Ground points with relief and their exact frame-camera image (col, row) in px."""
    rng = np.random.default_rng(seed)
    ground = np.column_stack([rng.uniform(0, 1000, n), rng.uniform(0, 1000, n), rng.uniform(50, 300, n)])
    xy, in_front, _ = project_to_focal_plane(ground, centre, rotation_matrix(0.02, -0.03, 0.3), 100.0)
    assert np.all(in_front)
    col_row = np.column_stack([xy[:, 0] / 0.01 + 4000.0, 4000.0 - xy[:, 1] / 0.01])
    return ground, col_row


def test_dlt_reproduces_a_frame_camera_exactly():
    ground, image = frame_camera_points(60)
    model = DLTModel.fit(ground[:20], image[:20], sigma_px=0.5)
    assert model.fit_result.converged
    np.testing.assert_allclose(model.project(ground[20:]).col_row, image[20:], atol=1e-6)
    located = model.localize(image[20:], ground[20:, 2])
    np.testing.assert_allclose(located.xyz, ground[20:], atol=1e-6)
    assert np.all(located.status == status.OK)


def test_affine_fit_equals_independent_least_squares_with_covariance():
    """Coefficients and covariance against numpy's lstsq on the same normalised design."""
    rng = np.random.default_rng(3)
    ground, image = frame_camera_points(50, seed=3)
    image = image + rng.normal(0, 0.5, image.shape)
    model = AffineModel.fit(ground, image, sigma_px=0.5)
    gn, im = model.ground_normalisation, model.image_normalisation
    u, v = gn.normalise(ground), im.normalise(image)
    design = np.column_stack([u, np.ones(len(u))])
    solution, *_ = np.linalg.lstsq(design, v, rcond=None)
    np.testing.assert_allclose(model.coefficients, np.concatenate([solution[:, 0], solution[:, 1]]), atol=1e-9)
    residual_px = (design @ solution - v) * im.scale
    sigma0 = np.sqrt(np.sum((residual_px / 0.5) ** 2) / (2 * len(u) - 8))
    assert model.fit_result.sigma0 == pytest.approx(sigma0, rel=1e-8)
    np.testing.assert_allclose(model.fit_result.residuals, residual_px, atol=1e-7)
    q = np.linalg.inv(design.T @ design)
    expected = np.zeros((8, 8))
    expected[:4, :4] = q * (0.5 / im.scale[0]) ** 2
    expected[4:, 4:] = q * (0.5 / im.scale[1]) ** 2
    np.testing.assert_allclose(model.covariance, sigma0**2 * expected, rtol=1e-6, atol=1e-14)


def test_dlt_sigma0_matches_the_noise():
    ground, image = frame_camera_points(400, seed=4)
    image = image + np.random.default_rng(4).normal(0, 0.5, image.shape)
    model = DLTModel.fit(ground, image, sigma_px=0.5)
    # sigma0 of 789 degrees of freedom: 1 +- 0.025 (1 sigma).
    assert 0.9 < model.fit_result.sigma0 < 1.1


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_poly2d_fit_against_lstsq_and_inverse_round_trip(degree):
    rng = np.random.default_rng(degree)
    image = np.column_stack([rng.uniform(0, 8000, 80), rng.uniform(0, 6000, 80)])
    # A smooth cubic image -> ground mapping plus noise.
    ground = np.column_stack([
        500000 + 0.5 * image[:, 0] + 0.02 * image[:, 1] + 2e-6 * image[:, 0] * image[:, 1],
        4000000 - 0.5 * image[:, 1] + 1e-9 * image[:, 0] ** 3,
    ]) + rng.normal(0, 0.1, (80, 2))
    model = Poly2DModel.fit(image, ground, degree=degree, sigma_m=0.1)
    u = model.fit_result.input_normalisation.normalise(image)
    terms = [(p, q) for p, q in [(0, 0), (1, 0), (0, 1), (2, 0), (3, 0), (1, 1), (2, 1), (1, 2), (0, 2), (0, 3)]
             if p + q <= degree]
    design = np.column_stack([u[:, 0] ** p * u[:, 1] ** q for p, q in terms])
    v = model.fit_result.output_normalisation.normalise(ground)
    solution, *_ = np.linalg.lstsq(design, v, rcond=None)
    np.testing.assert_allclose(model.coefficients, np.concatenate([solution[:, 0], solution[:, 1]]), atol=1e-9)
    # Inverse by Newton: ground -> image -> ground.
    located = model.localize(image[:10], height=np.arange(10.0))
    np.testing.assert_allclose(located.xyz[:, 2], np.arange(10.0))
    back = model.project(located.xyz)
    assert np.all(back.status == status.OK)
    np.testing.assert_allclose(back.col_row, image[:10], atol=1e-6)


def test_status_for_nan_and_singular_points():
    ground, image = frame_camera_points(20)
    model = DLTModel.fit(ground, image)
    bad = ground[:3].copy()
    bad[1, 0] = np.nan
    projection = model.project(bad)
    assert projection.status.tolist() == [status.OK, status.INVALID_INPUT, status.OK]
    assert np.all(np.isnan(projection.col_row[1]))
    located = model.localize(image[:3], [100.0, np.nan, 100.0])
    assert located.status.tolist() == [status.OK, status.INVALID_INPUT, status.OK]
    poly = Poly2DModel.fit(image, ground, degree=2)
    assert poly.project([[np.nan, 0.0]]).status.tolist() == [status.INVALID_INPUT]


def test_too_few_points_are_refused():
    ground, image = frame_camera_points(10)
    with pytest.raises(NotSolvableError, match="dlt: needs at least 6 control points.*found 5"):
        DLTModel.fit(ground[:5], image[:5])
    with pytest.raises(NotSolvableError, match="affine: needs at least 4 control points.*found 3"):
        AffineModel.fit(ground[:3], image[:3])
    with pytest.raises(NotSolvableError, match=r"degree 3\): needs at least 10 control points"):
        Poly2DModel.fit(image[:9], ground[:9], degree=3)


def test_degenerate_configurations_are_refused():
    ground, image = frame_camera_points(20)
    flat = ground.copy()
    flat[:, 2] = 120.0  # no relief: height terms undetermined
    with pytest.raises(DegenerateGeometryError, match="lie on one plane"):
        AffineModel.fit(flat, image)
    with pytest.raises(DegenerateGeometryError, match="lie on one plane"):
        DLTModel.fit(flat, image)
    line = np.column_stack([np.linspace(0, 1000, 20), np.linspace(0, 500, 20)])
    with pytest.raises(DegenerateGeometryError, match="image points are collinear"):
        Poly2DModel.fit(line, ground[:, :2], degree=1)


def test_nan_and_shape_errors_name_the_argument_and_row():
    ground, image = frame_camera_points(10)
    ground[4, 1] = np.nan
    with pytest.raises(InputError, match="ground_xyz: expected finite coordinates.*first row 4"):
        DLTModel.fit(ground, image)
    with pytest.raises(InputError, match=r"col_row: expected an array of shape \(n, 2\)"):
        AffineModel.fit(np.nan_to_num(ground), image[:, :1])
    with pytest.raises(InputError, match="expected 10 rows"):
        AffineModel.fit(np.nan_to_num(ground), image[:8])
    with pytest.raises(InputError, match="sigma must be finite and positive"):
        AffineModel.fit(np.nan_to_num(ground), image, sigma_px=0.0)


def _finite_difference_check(kind, values, data, step=1e-6, constants=()):
    raw, jacobians = kind.evaluate(values, data, constants=constants)
    for position, value in enumerate(values):
        numeric = np.zeros_like(jacobians[position])
        for k in range(value.shape[1]):
            plus = [v.copy() for v in values]
            minus = [v.copy() for v in values]
            plus[position][:, k] += step
            minus[position][:, k] -= step
            numeric[:, :, k] = (kind.evaluate(plus, data, constants=constants)[0]
                                - kind.evaluate(minus, data, constants=constants)[0]) / (2 * step)
        np.testing.assert_allclose(jacobians[position], numeric, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("form", [AffineForm(), DLTForm(), Poly2DForm(1), Poly2DForm(2), Poly2DForm(3)],
                         ids=lambda f: "_".join(map(str, f.key)))
def test_fit_jacobians_against_finite_differences(form):
    rng = np.random.default_rng(7)
    n = 6
    c = rng.normal(0, 0.3, (n, form.n_coefficients))
    data = np.hstack([rng.uniform(-1, 1, (n, form.input_dim)), rng.uniform(-1, 1, (n, 2))])
    kind = fit_kind(form)
    raw, _ = kind.evaluate([c], data)
    np.testing.assert_allclose(raw, np.stack([form.evaluate(ci, di[None, :form.input_dim])[0]
                                              for ci, di in zip(c, data)]) - data[:, form.input_dim:], atol=1e-12)
    _finite_difference_check(kind, [c], data)
    # The numpy design matrix used for the rank check is the same derivative.
    for ci, di in zip(c, data):
        _, (jac,) = kind.evaluate([ci[None, :]], di[None, :])
        np.testing.assert_allclose(form.coefficient_jacobian(ci, di[None, :form.input_dim]), jac, atol=1e-10)


@pytest.mark.parametrize("form", [AffineForm(), DLTForm()], ids=lambda f: f.name)
def test_intersection_jacobians_against_finite_differences(form):
    rng = np.random.default_rng(8)
    n = 5
    c = rng.normal(0, 0.3, (n, form.n_coefficients))
    points = rng.uniform(0, 1000, (n, 3))
    norms = np.hstack([rng.uniform(0, 1000, (n, 3)), rng.uniform(200, 600, (n, 3)), rng.uniform(0, 4000, (n, 2)),
                       rng.uniform(1000, 3000, (n, 2))])  # one constant row of normalisations per observation
    observed = rng.uniform(0, 8000, (n, 2))
    kind = intersection_kind(form)
    raw, _ = kind.evaluate([c, points], observed, constants=[norms])
    u = (points - norms[:, 0:3]) / norms[:, 3:6]
    v = np.stack([form.evaluate(ci, ui[None, :])[0] for ci, ui in zip(c, u)])
    np.testing.assert_allclose(raw, norms[:, 6:8] + norms[:, 8:10] * v - observed, rtol=1e-12, atol=1e-9)
    _finite_difference_check(kind, [c, points], observed, step=1e-4, constants=[norms])


def test_multi_image_intersection_recovers_ground():
    n = 40
    ground, image_a = frame_camera_points(n, seed=9, centre=(300.0, 500.0, 1500.0))
    _, image_b = frame_camera_points(n, seed=9, centre=(700.0, 500.0, 1500.0))
    models = [DLTModel.fit(ground[:15], image_a[:15]), DLTModel.fit(ground[:15], image_b[:15])]
    located = intersect(models, np.repeat([0, 1], n), np.tile(np.arange(n), 2), np.vstack([image_a, image_b]), n)
    assert np.all(located.status == status.OK)
    np.testing.assert_allclose(located.xyz, ground, atol=1e-6)
    # A point seen in one image only cannot be intersected.
    one = intersect(models, [0, 0, 1], [0, 1, 1], np.vstack([image_a[:2], image_b[1:2]]), 2)
    assert one.status.tolist() == [status.SINGULAR, status.OK]


@pytest.mark.parametrize("cls", [DLTModel, AffineModel], ids=["dlt", "affine"])
def test_coefficients_in_units_are_the_chapter_equations(cls):
    """The raw coefficients in the chapter's equations reproduce project(); covariance by Monte Carlo."""
    rng = np.random.default_rng(12)
    ground, image = frame_camera_points(60, seed=12)
    image = image + rng.normal(0, 0.5, image.shape)
    model = cls.fit(ground, image, sigma_px=0.5)
    values, covariance = model.coefficients_in_units()
    g = np.column_stack([ground, np.ones(len(ground))])
    if cls is DLTModel:
        den = g[:, :3] @ values[8:11] + 1.0
        predicted = np.column_stack([g @ values[0:4] / den, g @ values[4:8] / den])
    else:
        predicted = np.column_stack([g @ values[0:4], g @ values[4:8]])
    np.testing.assert_allclose(predicted, model.project(ground).col_row, atol=1e-6)
    # Propagated covariance against the spread of refits to resampled noise.
    draws = []
    centre = model.project(ground).col_row
    for k in range(100):  # relative error of the spread about 7 %
        noisy = centre + np.random.default_rng(100 + k).normal(0, 0.5, image.shape)
        draws.append(cls.fit(ground, noisy, sigma_px=0.5).coefficients_in_units()[0])
    spread = np.std(np.array(draws), axis=0)
    predicted_sigma = np.sqrt(np.diag(covariance)) / model.fit_result.sigma0
    np.testing.assert_allclose(spread, predicted_sigma, rtol=0.25)


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_poly2d_input_jacobian_of_the_newton_inverse_against_finite_differences(degree):
    form = Poly2DForm(degree)
    rng = np.random.default_rng(degree + 20)
    c = rng.normal(0, 0.5, form.n_coefficients)
    u = rng.uniform(-1, 1, (7, 2))
    h = 1e-6
    numeric = np.stack([(form.evaluate(c, u + h * e) - form.evaluate(c, u - h * e)) / (2 * h)
                        for e in np.eye(2)], axis=-1)
    np.testing.assert_allclose(form.input_jacobian(c, u), numeric, rtol=1e-7, atol=1e-9)


def test_generated_evaluation_is_the_chapter_equations():
    """evaluate() (generated from each form's sx) against the chapter's equations written out here."""
    from pushbroom.empirical.poly2d import CHAPTER_TERMS

    rng = np.random.default_rng(31)
    u3, u2 = rng.uniform(-1, 1, (50, 3)), rng.uniform(-1, 1, (50, 2))
    g = np.column_stack([u3, np.ones(50)])
    c = rng.normal(0, 0.4, 11)
    den = u3 @ c[8:11] + 1.0
    np.testing.assert_allclose(DLTForm().evaluate(c, u3), np.column_stack([g @ c[0:4] / den, g @ c[4:8] / den]),
                               rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(AffineForm().evaluate(c[:8], u3), np.column_stack([g @ c[0:4], g @ c[4:8]]),
                               rtol=1e-14, atol=1e-14)
    for degree in (1, 2, 3):
        form = Poly2DForm(degree)
        coefficients = rng.normal(0, 0.4, form.n_coefficients)
        basis = np.column_stack([u2[:, 0] ** p * u2[:, 1] ** q for p, q in CHAPTER_TERMS if p + q <= degree])
        m = basis.shape[1]
        np.testing.assert_allclose(form.evaluate(coefficients, u2),
                                   np.column_stack([basis @ coefficients[:m], basis @ coefficients[m:]]),
                                   rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(form.basis(u2), basis, rtol=1e-15, atol=1e-15)  # the design matrix


@pytest.mark.parametrize("form", [AffineForm(), DLTForm(), Poly2DForm(3)], ids=lambda f: "_".join(map(str, f.key)))
def test_generated_jacobians_against_finite_differences(form):
    rng = np.random.default_rng(32)
    c = rng.normal(0, 0.3, form.n_coefficients)
    u = rng.uniform(-1, 1, (9, form.input_dim))
    h = 1e-6
    numeric_c = np.stack([(form.evaluate(c + h * e, u) - form.evaluate(c - h * e, u)) / (2 * h)
                          for e in np.eye(form.n_coefficients)], axis=-1)
    numeric_u = np.stack([(form.evaluate(c, u + h * e) - form.evaluate(c, u - h * e)) / (2 * h)
                          for e in np.eye(form.input_dim)], axis=-1)
    np.testing.assert_allclose(form.coefficient_jacobian(c, u), numeric_c, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(form.input_jacobian(c, u), numeric_u, rtol=1e-7, atol=1e-9)
