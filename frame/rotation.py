"""Omega-phi-kappa rotation of the course chapter, and minimal local increments.

Convention (course chapter, eq. 3.3-3.8; docs/project-format.md): the matrix

    M = M_kappa . M_phi . M_omega

rotates object-space vectors into the image system, x = lambda . M . (X - X_c), with

    m11 =  cos(phi) cos(kappa)
    m12 =  cos(omega) sin(kappa) + sin(omega) sin(phi) cos(kappa)
    m13 =  sin(omega) sin(kappa) - cos(omega) sin(phi) cos(kappa)
    m21 = -cos(phi) sin(kappa)
    m22 =  cos(omega) cos(kappa) - sin(omega) sin(phi) sin(kappa)
    m23 =  sin(omega) cos(kappa) + cos(omega) sin(phi) sin(kappa)
    m31 =  sin(phi)
    m32 = -sin(omega) cos(phi)
    m33 =  cos(omega) cos(phi)

All functions are vectorised: angles of shape ``(...)`` give matrices of shape ``(..., 3, 3)``.
Angles are radians.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .errors import InputError

__all__ = [
    "rotation_matrix",
    "rotation_matrix_sx",
    "opk_from_rotation",
    "rotation_from_elements_sx",
    "rotation_from_rotvec",
    "rotation_from_rotvec_sx",
    "rotvec_from_rotation",
    "rotation_from_quaternion",
    "quaternion_from_rotation",
    "skew",
]


def rotation_matrix(omega, phi, kappa):
    """Object-to-image rotation M = M_kappa M_phi M_omega of the course chapter.

    Parameters
    ----------
    omega, phi, kappa : array_like
        Rotation angles in radians about the x, y and z axes; broadcast together to shape ``S``.

    Returns
    -------
    ndarray, shape ``S + (3, 3)``
        The matrices M with the chapter's nine elements (see the module docstring).

    Examples
    --------
    >>> import numpy as np
    >>> rotation_matrix(0.0, 0.0, np.pi / 2).round(12) + 0.0  # + 0.0 turns -0. into 0.
    array([[ 0.,  1.,  0.],
           [-1.,  0.,  0.],
           [ 0.,  0.,  1.]])
    """
    omega, phi, kappa = np.broadcast_arrays(
        np.asarray(omega, dtype=float), np.asarray(phi, dtype=float), np.asarray(kappa, dtype=float)
    )
    m = np.empty(omega.shape + (3, 3))
    for i, row in enumerate(_opk_elements(omega, phi, kappa, np.sin, np.cos)):
        for j, element in enumerate(row):
            m[..., i, j] = element
    return m


def _opk_elements(omega, phi, kappa, sin, cos):
    """The nine elements of M = M_kappa M_phi M_omega (rows), with ``sin``/``cos`` of numpy or CasADi."""
    so, co = sin(omega), cos(omega)
    sp, cp = sin(phi), cos(phi)
    sk, ck = sin(kappa), cos(kappa)
    return ((cp * ck, co * sk + so * sp * ck, so * sk - co * sp * ck),
            (-cp * sk, co * ck - so * sp * sk, so * ck + co * sp * sk),
            (sp, -so * cp, co * cp))


def rotation_matrix_sx(omega, phi, kappa):
    """:func:`rotation_matrix` as a CasADi SX 3 x 3 matrix of SX angles (the same elements)."""
    return ca.vertcat(*(ca.horzcat(*row) for row in _opk_elements(omega, phi, kappa, ca.sin, ca.cos)))


def opk_from_rotation(m):
    """Inverse of :func:`rotation_matrix`: omega, phi, kappa of a rotation matrix.

    From m31 = sin(phi), m32 = -sin(omega) cos(phi), m33 = cos(omega) cos(phi),
    m21 = -cos(phi) sin(kappa), m11 = cos(phi) cos(kappa):

        phi   = atan2(m31, hypot(m32, m33))      in [-pi/2, pi/2]
        omega = atan2(-m32, m33)                 in (-pi, pi]
        kappa = atan2(-m21, m11)                 in (-pi, pi]

    At phi = +-pi/2 (gimbal lock) only omega +- kappa is defined; there kappa is set to 0 and
    omega absorbs the whole rotation about the common axis.

    Parameters
    ----------
    m : array_like, shape ``(..., 3, 3)``
        Rotation matrices.

    Returns
    -------
    omega, phi, kappa : ndarray, shape ``(...)``
        Angles in radians.
    """
    m = np.asarray(m, dtype=float)
    if m.shape[-2:] != (3, 3):
        raise InputError(f"opk_from_rotation: argument 'm' must have shape (..., 3, 3), found {m.shape}")
    phi = np.arctan2(m[..., 2, 0], np.hypot(m[..., 2, 1], m[..., 2, 2]))
    omega = np.arctan2(-m[..., 2, 1], m[..., 2, 2])
    kappa = np.arctan2(-m[..., 1, 0], m[..., 0, 0])
    locked = np.hypot(m[..., 0, 0], m[..., 1, 0]) < 1e-12
    if np.any(locked):
        # With cos(phi) = 0, M = M_kappa M_phi M_omega depends on omega + sign(phi) kappa only;
        # m12 = cos(omega + s kappa)... choose kappa = 0 and read omega from the first row.
        s = np.sign(m[..., 2, 0])
        omega_locked = np.arctan2(m[..., 1, 2] * 1.0, m[..., 1, 1])
        omega = np.where(locked, omega_locked, omega)
        kappa = np.where(locked, 0.0, kappa)
        phi = np.where(locked, s * np.pi / 2, phi)
    return omega, phi, kappa


def skew(v):
    """Cross-product matrix [v]x with [v]x w = v x w; shape ``(..., 3)`` -> ``(..., 3, 3)``."""
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def rotation_from_elements_sx(elements):
    """CasADi SX (3, 3) rotation from its 9 elements stored row-major (m11, m12, ..., m33)."""
    return ca.reshape(elements, 3, 3).T


def rotation_from_rotvec_sx(rotvec):
    """Rodrigues' formula as CasADi SX: the rotation exp([r]x) (3 x 3) of an SX 3-vector r (radians).

    R = I + a [r]x + b [r]x^2 with t = |r|, a = sin(t)/t, b = (1 - cos(t))/t^2, and their series
    a = 1 - t^2/6 + t^4/120, b = 1/2 - t^2/24 + t^4/720 below t^2 = 1e-8 (where the quotients lose
    their accuracy; the series is exact there to far below the rounding of the result).  Written
    element-wise with [r]x^2 = r r^T - t^2 I.  At r = 0 the series branch is taken, so the
    derivative there is d/dr exp([r]x) = [dr]x: the minimal rotation increment of the solver.
    This is the one definition of the exponential; :func:`rotation_from_rotvec` evaluates it.
    """
    x, y, z = rotvec[0], rotvec[1], rotvec[2]
    t2 = x * x + y * y + z * z
    small = t2 < 1e-8
    t = ca.sqrt(ca.if_else(small, 1.0, t2))  # a finite value in the branch not taken
    a = ca.if_else(small, 1.0 - t2 / 6.0 + t2 * t2 / 120.0, ca.sin(t) / t)
    b = ca.if_else(small, 0.5 - t2 / 24.0 + t2 * t2 / 720.0, (1.0 - ca.cos(t)) / (t * t))
    diagonal = 1.0 - b * t2
    bxy, bxz, byz = b * x * y, b * x * z, b * y * z
    ax, ay, az = a * x, a * y, a * z
    return ca.vertcat(
        ca.horzcat(diagonal + b * x * x, bxy - az, bxz + ay),
        ca.horzcat(bxy + az, diagonal + b * y * y, byz - ax),
        ca.horzcat(bxz - ay, byz + ax, diagonal + b * z * z),
    )


def _rotation_from_rotvec_function():
    r = ca.SX.sym("rotvec", 3)
    return ca.Function("rotation_from_rotvec", [r], [ca.densify(rotation_from_rotvec_sx(r))])


def rotation_from_rotvec(rotvec):
    """Rodrigues' formula: the rotation exp([r]x) of a rotation vector r (radians).

    R = I + sin(t)/t [r]x + (1 - cos(t))/t^2 [r]x^2 with t = |r|, series-expanded near t = 0
    (:func:`rotation_from_rotvec_sx`, evaluated by the core's generated code).  This is the
    minimal (3-parameter) local increment used to update attitudes: the solver applies
    M_new = exp([d]x) M, which is regular at every attitude.

    Parameters
    ----------
    rotvec : array_like, shape ``(..., 3)``

    Returns
    -------
    ndarray, shape ``(..., 3, 3)``
    """
    from .adjustment.codegen import generated_function

    r = np.asarray(rotvec, dtype=float)
    if r.ndim == 0 or r.shape[-1] != 3:
        raise InputError(f"rotation_from_rotvec: argument 'rotvec' must have shape (..., 3), found {r.shape}")
    (rotation,) = generated_function("rotation_from_rotvec", _rotation_from_rotvec_function).broadcast(r)
    return rotation


def rotvec_from_rotation(m):
    """Inverse of :func:`rotation_from_rotvec`: the rotation vector of angle t in [0, pi].

    With the axis part a = (m32 - m23, m13 - m31, m21 - m12) = 2 sin(t) n and
    cos(t) = (trace - 1) / 2, the angle is t = atan2(|a| / 2, cos t) and, for t < pi/2,
    r = t / (2 sin t) * a (series-expanded near t = 0).  For t >= pi/2, where a loses its
    accuracy (it vanishes at t = pi), the axis comes from the symmetric part,
    (M + M^T)/2 - cos(t) I = (1 - cos t) n n^T, with the sign of n taken from a.  At t = pi
    exactly, r and -r are the same rotation; either may be returned.

    Parameters
    ----------
    m : array_like, shape ``(..., 3, 3)``

    Returns
    -------
    ndarray, shape ``(..., 3)``
    """
    m = np.asarray(m, dtype=float)
    cos_t = np.clip((np.trace(m, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    axis = np.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1)
    sin_t = 0.5 * np.linalg.norm(axis, axis=-1)
    t = np.arctan2(sin_t, cos_t)
    small = sin_t < 1e-8
    factor = np.where(small, 0.5 + t * t / 12.0, t / (2.0 * np.where(small, 1.0, sin_t)))
    r = factor[..., None] * axis
    large = cos_t < 0.0  # t > pi/2
    if np.any(large):
        sym = 0.5 * (m + np.swapaxes(m, -1, -2)) - cos_t[..., None, None] * np.eye(3)
        diag = np.diagonal(sym, axis1=-2, axis2=-1)
        k = np.argmax(diag, axis=-1)
        col = np.take_along_axis(sym, k[..., None, None], axis=-1)[..., 0]
        n = col / np.linalg.norm(col, axis=-1, keepdims=True)
        sign = np.where(np.sum(n * axis, axis=-1) < 0.0, -1.0, 1.0)
        r = np.where(large[..., None], (sign * t)[..., None] * n, r)
    return r


def rotation_from_quaternion(q, scalar_first: bool = False):
    """Rotation matrices R v = q v q* of quaternions (Hamilton convention), normalised first.

    With q = (x, y, z, w) (scalar last; ``scalar_first=True`` reads (w, x, y, z)):

        R = [[1 - 2(y^2 + z^2), 2(x y - z w),     2(x z + y w)],
             [2(x y + z w),     1 - 2(x^2 + z^2), 2(y z - x w)],
             [2(x z - y w),     2(y z + x w),     1 - 2(x^2 + y^2)]]

    Parameters
    ----------
    q : array_like, shape (..., 4)
    scalar_first : bool

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (4,):
        raise InputError(f"rotation_from_quaternion: expected quaternions of shape (..., 4), found {q.shape}")
    if scalar_first:
        q = np.concatenate([q[..., 1:], q[..., :1]], axis=-1)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    r = np.empty(q.shape[:-1] + (3, 3))
    r[..., 0, 0] = 1 - 2 * (y * y + z * z)
    r[..., 0, 1] = 2 * (x * y - z * w)
    r[..., 0, 2] = 2 * (x * z + y * w)
    r[..., 1, 0] = 2 * (x * y + z * w)
    r[..., 1, 1] = 1 - 2 * (x * x + z * z)
    r[..., 1, 2] = 2 * (y * z - x * w)
    r[..., 2, 0] = 2 * (x * z - y * w)
    r[..., 2, 1] = 2 * (y * z + x * w)
    r[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def quaternion_from_rotation(m, scalar_first: bool = False):
    """Unit quaternions of rotation matrices, the inverse of :func:`rotation_from_quaternion`.

    Shepperd's method: of 4w^2 = 1 + m11 + m22 + m33, 4x^2 = 1 + m11 - m22 - m33, 4y^2 = 1 - m11
    + m22 - m33 and 4z^2 = 1 - m11 - m22 + m33 the largest gives its component from a square root,
    and the other three come from the off-diagonal sums and differences divided by it, e.g. with w
    largest: x = (m32 - m23) / 4w, y = (m13 - m31) / 4w, z = (m21 - m12) / 4w.  This never divides
    by a small number.  The sign is chosen with w >= 0 (q and -q are the same rotation).

    Parameters
    ----------
    m : array_like, shape (..., 3, 3)
        Rotation matrices.
    scalar_first : bool
        Return (w, x, y, z) instead of (x, y, z, w).

    Returns
    -------
    ndarray, shape (..., 4)
    """
    m = np.asarray(m, dtype=float)
    if m.shape[-2:] != (3, 3):
        raise InputError(f"quaternion_from_rotation: argument 'm' must have shape (..., 3, 3), found {m.shape}")
    d0, d1, d2 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    squares = np.stack([1 + d0 + d1 + d2, 1 + d0 - d1 - d2, 1 - d0 + d1 - d2, 1 - d0 - d1 + d2], axis=-1)
    largest = np.argmax(squares, axis=-1)
    root = np.sqrt(np.maximum(np.take_along_axis(squares, largest[..., None], axis=-1)[..., 0], 0.0))
    denominator = 2.0 * root  # = 4 * (the largest component)
    sum_xy, sum_xz, sum_yz = m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1]
    dif_x, dif_y, dif_z = m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]
    half = root / 2.0
    candidates = np.stack([
        np.stack([half, dif_x / denominator, dif_y / denominator, dif_z / denominator], axis=-1),  # w largest
        np.stack([dif_x / denominator, half, sum_xy / denominator, sum_xz / denominator], axis=-1),  # x largest
        np.stack([dif_y / denominator, sum_xy / denominator, half, sum_yz / denominator], axis=-1),  # y largest
        np.stack([dif_z / denominator, sum_xz / denominator, sum_yz / denominator, half], axis=-1),  # z largest
    ], axis=-2)
    wxyz = np.take_along_axis(candidates, largest[..., None, None], axis=-2)[..., 0, :]
    wxyz = np.where(wxyz[..., :1] < 0, -wxyz, wxyz)
    wxyz = wxyz / np.linalg.norm(wxyz, axis=-1, keepdims=True)
    return wxyz if scalar_first else np.concatenate([wxyz[..., 1:], wxyz[..., :1]], axis=-1)
