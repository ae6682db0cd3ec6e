"""The set radial_tangential: the inverse of the forward distortion written out here, its Jacobians
against finite differences, the check of its values, and the adjustment with it."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from frame.block import FrameCameraSpec
from frame.errors import ProjectFormatError
from frame.self_calibration import FocalPlaneGeometry, model_for

GEOMETRY = FocalPlaneGeometry.from_format(4000, 3000, 0.004)  # 16 x 12 mm
INTERIOR = np.array([12.0, 0.03, -0.02])  # f = 3000 px
VALUES = np.array([0.002, -0.12, 0.03, 8e-4, -5e-4])  # aspect, k1, k2, p1, p2


def forward(xy_ideal_mm, interior, values):
    """The distortion of the ideal point, written from the module's formulas (independent of its code)."""
    f, x0, y0 = interior
    aspect, k1, k2, p1, p2 = values
    fx = f * (1 + aspect)
    u, v = (xy_ideal_mm[:, 0] - x0) / f, -(xy_ideal_mm[:, 1] - y0) / f
    r2 = u * u + v * v
    radial = k1 * r2 + k2 * r2 ** 2
    ud = u + u * radial + 2 * p1 * u * v + p2 * (r2 + 2 * u * u)
    vd = v + v * radial + 2 * p2 * u * v + p1 * (r2 + 2 * v * v)
    return np.column_stack([x0 + fx * ud, y0 - f * vd])


def test_correction_inverts_the_forward_distortion_over_the_format():
    model = model_for("radial_tangential")
    rng = np.random.default_rng(1)
    ideal = rng.uniform([-7.5, -5.5], [7.5, 5.5], (500, 2))
    measured = forward(ideal, INTERIOR, VALUES)
    corrected = measured + model.correction(measured, INTERIOR, VALUES, GEOMETRY)
    np.testing.assert_allclose(corrected, ideal, rtol=0, atol=1e-12)  # mm: 2.5e-10 px
    assert np.max(np.abs(measured - ideal)) > 0.3  # the distortion is large (~75 px at the corners)


def test_simulator_distort_is_the_forward_model():
    """The generic fixed-point inversion of the correction (the simulator's) gives the forward distortion."""
    model = model_for("radial_tangential")
    ideal = np.array([[5.0, -4.0], [-7.0, 5.0], [0.1, 0.2]])
    np.testing.assert_allclose(model.distort(ideal, INTERIOR, VALUES, GEOMETRY), forward(ideal, INTERIOR, VALUES),
                               rtol=0, atol=1e-9)


def test_jacobian_matches_finite_differences():
    model = model_for("radial_tangential")
    xy, interior, p, g = ca.SX.sym("xy", 2), ca.SX.sym("i", 3), ca.SX.sym("p", 5), ca.SX.sym("g", 2)
    out = model.correction_sx(xy, interior, p, g)
    jac = ca.Function("j", [xy, interior, p, g], [ca.jacobian(out, ca.vertcat(xy, interior, p))])
    rng = np.random.default_rng(2)
    for _ in range(5):
        x0 = np.concatenate([rng.uniform([-7, -5], [7, 5]), INTERIOR + rng.normal(0, 0.01, 3),
                             VALUES + rng.normal(0, 1e-3, 5)])
        analytic = np.array(jac(x0[:2], x0[2:5], x0[5:], GEOMETRY.as_array()))

        def f(v):
            return model.correction(v[:2], v[2:5], v[5:], GEOMETRY)[0]

        fd = np.empty_like(analytic)
        for k in range(len(x0)):
            h = 1e-5
            e = np.zeros_like(x0)
            e[k] = h
            fd[:, k] = (f(x0 + e) - f(x0 - e)) / (2 * h)
        scale = np.maximum(np.abs(fd).max(axis=0, keepdims=True), 1e-9)
        assert np.max(np.abs(analytic - fd) / scale) < 1e-6


def test_jacobian_is_the_implicit_derivative():
    """d(ideal)/d(k1) of the unrolled steps equals the implicit-function derivative -J^-1 dD/dk1."""
    model = model_for("radial_tangential")
    xy, interior, p, g = ca.SX.sym("xy", 2), ca.SX.sym("i", 3), ca.SX.sym("p", 5), ca.SX.sym("g", 2)
    jac = ca.Function("j", [xy, interior, p, g], [ca.jacobian(model.correction_sx(xy, interior, p, g), p)])
    measured = np.array([6.0, -4.0])
    ideal = measured + model.correction(measured, INTERIOR, VALUES, GEOMETRY)[0]
    # D(ideal; values) = measured: d ideal / d p = -(dD/d ideal)^-1 dD/dp, by differences of the forward model.
    h = 1e-6
    d_ideal = np.column_stack([(forward((ideal + e)[None], INTERIOR, VALUES) - forward((ideal - e)[None], INTERIOR,
                                                                                     VALUES))[0] / (2 * h)
                               for e in (np.array([h, 0]), np.array([0, h]))])
    d_values = np.column_stack([(forward(ideal[None], INTERIOR, VALUES + e) - forward(ideal[None], INTERIOR,
                                                                                      VALUES - e))[0] / (2 * h)
                                for e in np.eye(5) * h])
    implicit = -np.linalg.solve(d_ideal, d_values)
    np.testing.assert_allclose(np.array(jac(measured, INTERIOR, VALUES, GEOMETRY.as_array())), implicit, rtol=1e-6,
                               atol=1e-9)


@pytest.mark.parametrize("values,phrase", [
    ([0.0, -0.9, 0.0, 0.0, 0.0], "cannot be inverted"),   # barrel distortion folding back inside the image
    ([-1.5, 0.0, 0.0, 0.0, 0.0], "aspect"),
])
def test_check_values_refuses_what_cannot_be_inverted(values, phrase):
    model = model_for("radial_tangential")
    reason = model.check_values(values, [4.0, 0.0, 0.0], GEOMETRY)  # f = 1000 px: corners at r = 2.5
    assert reason is not None and phrase in reason
    assert model.check_values(VALUES, INTERIOR, GEOMETRY) is None


def test_project_reader_refuses_values_that_fold(tmp_path):
    from pushbroom.project import read_project
    from pushbroom.simulate.frame_block import FrameBlockSpec, simulate_frame_block

    simulate_frame_block(FrameBlockSpec(strips=1, images_per_strip=3, points_per_image=30, control_points=4,
                                        check_points=0, seed=2), tmp_path)
    toml = (tmp_path / "project.toml").read_text().replace('self_calibration = "none"',
                                                           'self_calibration = "radial_tangential"')
    toml += "\n[cameras.self_calibration_values]\nk1 = -5.0\n"
    (tmp_path / "project.toml").write_text(toml)
    with pytest.raises(ProjectFormatError) as error:
        read_project(tmp_path)
    assert "self_calibration_values" in str(error.value) and "radial_tangential" in str(error.value)


def test_adjustment_recovers_the_distortion(tmp_path):
    """A block simulated with the set's forward distortion, adjusted with k1, k2, p1, p2 free: the values come back."""
    from frame.bundle import adjust_block
    from pushbroom.project import read_project
    from pushbroom.simulate.frame_block import FrameBlockSpec, simulate_frame_block

    truth = {"k1": -0.08, "k2": 0.02, "p1": 3e-4, "p2": -2e-4}
    simulate_frame_block(FrameBlockSpec(strips=3, images_per_strip=6, points_per_image=150, control_points=8,
                                        check_points=10, margin_px=60.0, distortion="radial_tangential",
                                        distortion_values=truth, sigma_px=0.3, seed=4), tmp_path)
    block = read_project(tmp_path)
    camera: FrameCameraSpec = block.cameras["dmc"]
    camera.self_calibration = "radial_tangential"
    camera.self_calibration_values = np.zeros(5)
    camera.self_calibration_sigma = np.array([0.0, np.nan, np.nan, np.nan, np.nan])
    result = adjust_block(block)
    estimate = {p["name"]: (p["value"], p["sigma"]) for p in result.self_calibration[0]["parameters"]}
    for name, value in truth.items():
        got, sigma = estimate[name]
        assert abs(got - value) < 4 * sigma, (name, got, value, sigma)
