"""Tests of frame.rotation against the course chapter and scipy.spatial.transform.Rotation.

Correspondence with scipy (verified below, not assumed):
the chapter's elementary matrices M_omega, M_phi, M_kappa (eq. 3.3-3.5) are the TRANSPOSES of
the active (right-handed, counter-clockwise) rotations R_x(omega), R_y(phi), R_z(kappa) that
scipy builds.  Hence

    M = M_kappa M_phi M_omega = R_z^T R_y^T R_x^T = (R_x R_y R_z)^T
      = Rotation.from_euler("XYZ", [omega, phi, kappa]).as_matrix().T

(upper case "XYZ" = intrinsic axes: R_x(omega) R_y(phi) R_z(kappa)), which is the same rotation
as the extrinsic ``from_euler("zyx", [kappa, phi, omega])``.  The lower-case extrinsic
``"xyz"`` with [omega, phi, kappa] is NOT the chapter's matrix (test_scipy_lowercase_differs).
M rotates object vectors into the image axes; scipy's matrix (M^T) rotates image-axis vectors
into object space (world_from_camera).
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from frame.errors import InputError
from frame.rotation import opk_from_rotation, rotation_from_rotvec, rotation_matrix, rotvec_from_rotation, skew


def chapter_elements(omega, phi, kappa):
    """The nine elements exactly as printed in the chapter, written out independently."""
    so, co = np.sin(omega), np.cos(omega)
    sp, cp = np.sin(phi), np.cos(phi)
    sk, ck = np.sin(kappa), np.cos(kappa)
    return {
        (0, 0): cp * ck,
        (0, 1): co * sk + so * sp * ck,
        (0, 2): so * sk - co * sp * ck,
        (1, 0): -cp * sk,
        (1, 1): co * ck - so * sp * sk,
        (1, 2): so * ck + co * sp * sk,
        (2, 0): sp,
        (2, 1): -so * cp,
        (2, 2): co * cp,
    }


def chapter_product(omega, phi, kappa):
    """M_kappa M_phi M_omega from the chapter's elementary matrices 3.3-3.5."""
    co, so = np.cos(omega), np.sin(omega)
    cp, sp = np.cos(phi), np.sin(phi)
    ck, sk = np.cos(kappa), np.sin(kappa)
    m_omega = np.array([[1, 0, 0], [0, co, so], [0, -so, co]])
    m_phi = np.array([[cp, 0, -sp], [0, 1, 0], [sp, 0, cp]])
    m_kappa = np.array([[ck, sk, 0], [-sk, ck, 0], [0, 0, 1]])
    return m_kappa @ m_phi @ m_omega


def random_angles(rng, n):
    return (rng.uniform(-np.pi, np.pi, n), rng.uniform(-np.pi / 2, np.pi / 2, n), rng.uniform(-np.pi, np.pi, n))


def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def test_nine_elements_against_chapter(rng):
    omega, phi, kappa = random_angles(rng, 500)
    m = rotation_matrix(omega, phi, kappa)
    assert m.shape == (500, 3, 3)
    expected = chapter_elements(omega, phi, kappa)
    for (i, j), value in expected.items():
        np.testing.assert_allclose(m[:, i, j], value, rtol=0, atol=1e-15, err_msg=f"m{i + 1}{j + 1}")


def test_product_of_elementary_matrices(rng):
    for omega, phi, kappa in zip(*random_angles(rng, 50)):
        np.testing.assert_allclose(rotation_matrix(omega, phi, kappa), chapter_product(omega, phi, kappa),
                                   atol=1e-15)


def test_single_axis_rotations_follow_chapter():
    a = 0.3
    np.testing.assert_allclose(rotation_matrix(a, 0, 0),
                               [[1, 0, 0], [0, np.cos(a), np.sin(a)], [0, -np.sin(a), np.cos(a)]], atol=1e-15)
    np.testing.assert_allclose(rotation_matrix(0, a, 0),
                               [[np.cos(a), 0, -np.sin(a)], [0, 1, 0], [np.sin(a), 0, np.cos(a)]], atol=1e-15)
    np.testing.assert_allclose(rotation_matrix(0, 0, a),
                               [[np.cos(a), np.sin(a), 0], [-np.sin(a), np.cos(a), 0], [0, 0, 1]], atol=1e-15)


def test_against_scipy(rng):
    omega, phi, kappa = random_angles(rng, 500)
    m = rotation_matrix(omega, phi, kappa)
    angles = np.c_[omega, phi, kappa]
    intrinsic = Rotation.from_euler("XYZ", angles).as_matrix()
    np.testing.assert_allclose(m, np.swapaxes(intrinsic, 1, 2), atol=1e-14)
    extrinsic = Rotation.from_euler("zyx", angles[:, ::-1]).as_matrix()
    np.testing.assert_allclose(m, np.swapaxes(extrinsic, 1, 2), atol=1e-14)
    # the elementary matrices are transposed active rotations
    np.testing.assert_allclose(rotation_matrix(0.4, 0, 0), Rotation.from_euler("x", 0.4).as_matrix().T, atol=1e-15)
    np.testing.assert_allclose(rotation_matrix(0, 0.4, 0), Rotation.from_euler("y", 0.4).as_matrix().T, atol=1e-15)
    np.testing.assert_allclose(rotation_matrix(0, 0, 0.4), Rotation.from_euler("z", 0.4).as_matrix().T, atol=1e-15)


def test_scipy_lowercase_differs():
    angles = [0.3, -0.2, 0.7]
    lower = Rotation.from_euler("xyz", angles).as_matrix().T
    assert np.max(np.abs(rotation_matrix(*angles) - lower)) > 1e-2


def test_orthonormal_and_broadcasting(rng):
    omega = rng.uniform(-3, 3, (4, 5))
    m = rotation_matrix(omega, 0.2, rng.uniform(-3, 3, (1, 5)))
    assert m.shape == (4, 5, 3, 3)
    np.testing.assert_allclose(m @ np.swapaxes(m, -1, -2), np.broadcast_to(np.eye(3), m.shape), atol=1e-15)
    np.testing.assert_allclose(np.linalg.det(m), 1.0, atol=1e-14)
    assert rotation_matrix(0.1, 0.2, 0.3).shape == (3, 3)


def test_opk_round_trip_angles(rng):
    omega, phi, kappa = random_angles(rng, 5000)
    phi = np.clip(phi, -1.5, 1.5)  # away from gimbal lock the angles themselves come back
    o2, p2, k2 = opk_from_rotation(rotation_matrix(omega, phi, kappa))
    np.testing.assert_allclose(wrap(o2 - omega), 0, atol=1e-12)
    np.testing.assert_allclose(p2 - phi, 0, atol=1e-12)
    np.testing.assert_allclose(wrap(k2 - kappa), 0, atol=1e-12)


def test_opk_round_trip_matrices_everywhere(rng):
    omega, phi, kappa = random_angles(rng, 5000)
    m = rotation_matrix(omega, phi, kappa)
    np.testing.assert_allclose(rotation_matrix(*opk_from_rotation(m)), m, atol=1e-13)


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("delta", [0.0, 1e-14, 1e-12, 1e-9, 1e-6, 1e-3])
def test_opk_round_trip_near_gimbal_lock(rng, sign, delta):
    n = 500
    omega = rng.uniform(-np.pi, np.pi, n)
    kappa = rng.uniform(-np.pi, np.pi, n)
    phi = np.full(n, sign * (np.pi / 2 - delta))
    m = rotation_matrix(omega, phi, kappa)
    o2, p2, k2 = opk_from_rotation(m)
    # at (or next to) the lock only omega +- kappa is defined: compare matrices, not angles
    np.testing.assert_allclose(rotation_matrix(o2, p2, k2), m, atol=1e-12)
    assert np.all(np.abs(p2) <= np.pi / 2)


def test_opk_from_rotation_rejects_bad_shape():
    with pytest.raises(InputError, match="'m'"):
        opk_from_rotation(np.eye(2))


def test_skew_is_cross_product(rng):
    v, w = rng.normal(size=(2, 100, 3))
    np.testing.assert_allclose((skew(v) @ w[..., None])[..., 0], np.cross(v, w), atol=1e-14)
    np.testing.assert_allclose(skew(v), -np.swapaxes(skew(v), -1, -2))


def test_rotation_from_rotvec_against_scipy(rng):
    axes = rng.normal(size=(1000, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate([rng.uniform(0, np.pi, 990), [0.0, 1e-12, 1e-9, 1e-6, 1e-4, 1e-3, np.pi / 2,
                                                           np.pi - 1e-9, np.pi, 2.5]])
    r = axes * angles[:, None]
    np.testing.assert_allclose(rotation_from_rotvec(r), Rotation.from_rotvec(r).as_matrix(), atol=1e-14)


@pytest.mark.parametrize("angle", [0.0, 1e-12, 1e-8, 1e-5, 0.3, 1.0, np.pi / 2, 2.0, 3.0,
                                   np.pi - 1e-5, np.pi - 1e-8, np.pi - 1e-12, np.pi])
def test_rotvec_round_trip(rng, angle):
    axes = rng.normal(size=(300, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    r = axes * angle
    m = rotation_from_rotvec(r)
    r2 = rotvec_from_rotation(m)
    np.testing.assert_allclose(rotation_from_rotvec(r2), m, atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(r2, axis=1), angle, atol=1e-14)
    if angle < np.pi - 1e-6:  # at pi, r and -r are the same rotation
        np.testing.assert_allclose(r2, r, atol=1e-13)


def test_rotvec_of_strip_flown_backwards():
    """kappa = 180 deg (a strip flown in the opposite direction) is a rotation by pi about z."""
    r = rotvec_from_rotation(rotation_matrix(0.0, 0.0, np.pi))
    np.testing.assert_allclose(np.abs(r), [0, 0, np.pi], atol=1e-15)
    r = rotvec_from_rotation(rotation_matrix(0.01, -0.02, np.pi - 1e-9))
    np.testing.assert_allclose(rotation_from_rotvec(r), rotation_matrix(0.01, -0.02, np.pi - 1e-9), atol=1e-14)


def test_local_increment_is_left_multiplication():
    """M_new = exp([d]x) M: for M = I and d = (0, 0, t), M_new is M_kappa(-t) of the chapter."""
    t = 0.2
    np.testing.assert_allclose(rotation_from_rotvec([0, 0, t]), rotation_matrix(0, 0, -t), atol=1e-15)


def test_the_exponential_is_continuous_across_its_series_branch():
    """Just below and above t^2 = 1e-8, where the series replaces sin(t)/t and (1 - cos t)/t^2,
    the matrices agree with scipy to rounding, and the two sides meet."""
    axis = np.array([0.48, -0.6, 0.64])
    t = np.array([1e-4 * (1 - 1e-9), 1e-4 * (1 + 1e-9), 1e-4])
    r = axis[None, :] * t[:, None]
    m = rotation_from_rotvec(r)
    np.testing.assert_allclose(m, Rotation.from_rotvec(r).as_matrix(), atol=2e-16)
    np.testing.assert_allclose(m[0], m[1], atol=1e-12)


def test_the_symbolic_exponential_differentiates_to_the_cross_product_matrix():
    """d exp([r]x)/dr_k at r = 0 is [e_k]x (the solver's minimal increment), and away from 0 the
    generated Jacobian agrees with finite differences of the numeric exponential."""
    import casadi as ca

    from frame.rotation import rotation_from_rotvec_sx

    r = ca.SX.sym("r", 3)
    jacobian = ca.Function("j", [r], [ca.jacobian(ca.reshape(rotation_from_rotvec_sx(r).T, 9, 1), r)])
    at_zero = np.asarray(jacobian(np.zeros(3)))
    for k in range(3):
        np.testing.assert_array_equal(at_zero[:, k].reshape(3, 3), skew(np.eye(3)[k]))
    point = np.array([0.3, -1.1, 0.7])
    h = 1e-6
    numeric = np.stack([((rotation_from_rotvec(point + h * e) - rotation_from_rotvec(point - h * e)) / (2 * h)).ravel()
                        for e in np.eye(3)], axis=-1)
    np.testing.assert_allclose(np.asarray(jacobian(point)), numeric, atol=1e-9)


def test_the_casadi_form_has_the_same_elements(rng):
    import casadi as ca

    from frame.rotation import rotation_matrix_sx

    angles = ca.SX.sym("a", 3)
    function = ca.Function("m", [angles], [rotation_matrix_sx(angles[0], angles[1], angles[2])])
    for omega, phi, kappa in rng.uniform(-np.pi, np.pi, (20, 3)):
        np.testing.assert_allclose(np.array(function([omega, phi, kappa])), rotation_matrix(omega, phi, kappa),
                                   atol=1e-15)
