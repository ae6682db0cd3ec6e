"""Space resection: the exterior orientation of one frame image from control points.

Unknowns: the perspective centre X_c (metres) and the object-to-image rotation M, observed
through the collinearity equations (``frame.collinearity``) of n >= 3 control points.

1. **Closed-form start.**

   * Grunert's three-point solution (P3P; Haralick et al. 1994, Fischler & Bolles 1981).  With
     the unit image rays j_i = (x_i - x0, y_i - y0, -f) / |.| in the camera axes, the cosines
     cos(alpha) = j2.j3, cos(beta) = j1.j3, cos(gamma) = j1.j2, the object-space sides
     a = |P2 - P3|, b = |P1 - P3|, c = |P1 - P2| and the unknown distances s_i = |P_i - X_c|,
     the law of cosines gives

         s2^2 + s3^2 - 2 s2 s3 cos(alpha) = a^2
         s1^2 + s3^2 - 2 s1 s3 cos(beta)  = b^2
         s1^2 + s2^2 - 2 s1 s2 cos(gamma) = c^2.

     With s3 = v s1 this reduces to Grunert's quartic A4 v^4 + A3 v^3 + A2 v^2 + A1 v + A0 = 0;
     every real positive root gives s1^2 = b^2 / (1 + v^2 - 2 v cos(beta)), s3 = v s1 and s2
     from the third equation; the distances are polished by Newton's method on the three
     equations.  The camera-frame points q_i = s_i j_i = M (P_i - X_c) then give M and X_c by
     an SVD absolute orientation.  **Three points give up to four solutions.**
   * With n >= 6 points that are not coplanar, also the linear DLT: with the normalised image
     vector u_i = (-(x_i - x0)/f, -(y_i - y0)/f, 1) proportional to M (P_i - X_c), the 3 x 4
     matrix [B | p] with u_i ~ [B | p] (P_i, 1) is found by SVD; M is the rotation nearest to
     sign(det B) B and X_c = -B^-1 p.

   With n > 3 the P3P solutions of up to four well-spread triples (largest image triangles),
   the DLT solution and ``initial`` (if given) are scored by the weighted sum of squared
   reprojection residuals of all points (every point must lie in front of the camera); step 2
   runs from the three best starts and keeps the lowest final cost, since the least squares
   has local minima (notably with few, coplanar points).

   With exactly n = 3 the data cannot tell the solutions apart (each reproduces the three
   points exactly).  The rule is: if ``initial`` is given, the solution whose perspective
   centre is closest to ``initial``'s; otherwise, among the solutions whose perspective centre
   lies above the highest control point, the one whose optical axis (the camera's -z axis) is
   closest to the vertical (largest m33), which is the right choice for near-vertical aerial
   images.  The result lists every candidate and says which was chosen (``candidates``,
   ``chosen``, ``note``).

2. **Least squares** (Levenberg-Marquardt, starting as Gauss-Newton) over all points on the
   position and a local rotation increment d, M_new = exp([d]x) M
   (:func:`frame.rotation.rotation_from_rotvec`), with the Jacobian of
   :func:`frame.collinearity.collinearity_jacobian_exterior` and weights P = 1/sigma^2:

       (J^T P J + lambda diag(J^T P J)) delta = J^T P b,   b = observed - computed.

   The covariance of (X_c, Y_c, Z_c, d) is sigma0^2 (J^T P J)^-1 with the a posteriori
   sigma0^2 = v^T P v / (2n - 6) when 2n - 6 > 0, else the a priori sigma0 = 1.  The covariance
   of (X_c, Y_c, Z_c, omega, phi, kappa) is T C T^T with T = diag(I, G), G = d(omega, phi,
   kappa)/dd by central differences of :func:`frame.rotation.opk_from_rotation` (G is singular
   at phi = +-90 deg, where omega and kappa are not separately defined).

Units: image coordinates and their sigmas in mm, object space in metres, angles in radians.
Residuals are v = computed - observed, in mm.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import combinations

import numpy as np
from scipy.spatial import cKDTree

from . import arguments
from .collinearity import collinearity_jacobian_exterior, project_to_focal_plane
from .errors import ConvergenceError, DegenerateGeometryError, InputError
from .rotation import opk_from_rotation, rotation_from_rotvec, rotation_matrix

__all__ = ["ResectionResult", "space_resection", "p3p_grunert"]


@dataclass
class ResectionResult:
    """Result of :func:`space_resection`.

    Attributes
    ----------
    position : ndarray, shape (3,)
        Perspective centre X_c, Y_c, Z_c in metres.
    rotation : ndarray, shape (3, 3)
        Object-to-image rotation M.
    opk_rad : ndarray, shape (3,)
        omega, phi, kappa of M in radians (:func:`frame.rotation.opk_from_rotation`).
    covariance : ndarray, shape (6, 6)
        Covariance of (X_c, Y_c, Z_c, omega, phi, kappa) in m^2, m rad, rad^2; scaled by the a
        posteriori sigma0^2 when ``redundancy > 0``.
    cofactor : ndarray, shape (6, 6)
        The same for the a priori sigma0 = 1: T (J^T P J)^-1 T^T.
    covariance_rotvec : ndarray, shape (6, 6)
        Covariance of (X_c, Y_c, Z_c, d1, d2, d3), the local rotation increment; regular at
        every attitude.
    sigma0 : float
        sqrt(v^T P v / redundancy), or 1.0 (a priori) when ``redundancy == 0``.
    residuals_mm : ndarray, shape (n, 2)
        v = computed - observed image coordinates in mm.
    iterations : int
        Least-squares iterations.
    redundancy : int
        2n - 6.
    start : str
        Where the least squares started: ``"p3p"``, ``"dlt"`` or ``"initial"``.
    candidates : list of (ndarray (3,), ndarray (3, 3))
        The closed-form P3P solutions (position, rotation) of the first (with n = 3 the only)
        triple of control points.
    chosen : int or None
        Index in ``candidates`` of the start, None if the start was not one of them.
    note : str
        How the start was chosen (with exactly 3 points: which of the solutions and why).
    """

    position: np.ndarray
    rotation: np.ndarray
    opk_rad: np.ndarray
    covariance: np.ndarray
    cofactor: np.ndarray
    covariance_rotvec: np.ndarray
    sigma0: float
    residuals_mm: np.ndarray
    iterations: int
    redundancy: int
    start: str
    candidates: list = field(default_factory=list)
    chosen: int | None = None
    note: str = ""


# ---------------------------------------------------------------------------- closed forms
def _grunert_coefficients(a2, b2, c2, ca, cb, cg):
    """Coefficients (A4, A3, A2, A1, A0) of Grunert's quartic in v = s3 / s1 (Haralick 1994)."""
    q = (a2 - c2) / b2
    p = (a2 + c2) / b2
    return np.array([
        (q - 1.0) ** 2 - 4.0 * c2 / b2 * ca ** 2,
        4.0 * (q * (1.0 - q) * cb - (1.0 - p) * ca * cg + 2.0 * c2 / b2 * ca ** 2 * cb),
        2.0 * (q ** 2 - 1.0 + 2.0 * q ** 2 * cb ** 2 + 2.0 * (b2 - c2) / b2 * ca ** 2
               - 4.0 * p * ca * cb * cg + 2.0 * (b2 - a2) / b2 * cg ** 2),
        4.0 * (-q * (1.0 + q) * cb + 2.0 * a2 / b2 * cg ** 2 * cb - (1.0 - p) * ca * cg),
        (1.0 + q) ** 2 - 4.0 * a2 / b2 * cg ** 2,
    ])


def _absolute_orientation(p, q):
    """M, X_c with q_i = M (p_i - X_c) for matched points (k, 3), by SVD (Kabsch)."""
    pm, qm = p.mean(axis=0), q.mean(axis=0)
    h = (p - pm).T @ (q - qm)
    u, _, vt = np.linalg.svd(h)
    dfix = np.diag([1.0, 1.0, np.sign(np.linalg.det(vt.T @ u.T))])
    m = vt.T @ dfix @ u.T
    return pm - m.T @ qm, m


def p3p_grunert(xyz, rays, *, near_real=1e-4):
    """All solutions of the three-point resection (Grunert's quartic), see the module docstring.

    Parameters
    ----------
    xyz : array_like, shape (3, 3)
        The three object points (rows) in metres.
    rays : array_like, shape (3, 3)
        Their image rays in the camera axes, (x - x0, y - y0, -f) (any positive length).
    near_real : float, optional
        Complex roots v with |Im v| <= near_real * max(1, |v|) are taken as real (a double
        root split by rounding or noise).  Default 1e-4.  With a value >= 1e-3 (used for
        least-squares starts from noisy data) solutions whose distances do not satisfy the
        three equations to 1e-6 are kept as approximations instead of being dropped.

    Returns
    -------
    list of (position (3,), rotation (3, 3))
        Up to four (usually two or four) solutions with all three points in front of the
        camera; empty if none is real.
    """
    p = np.asarray(xyz, dtype=float)
    j = np.asarray(rays, dtype=float)
    if p.shape != (3, 3) or j.shape != (3, 3):
        raise InputError(f"p3p_grunert: 'xyz' and 'rays' must have shape (3, 3), found {p.shape} and {j.shape}")
    j = j / np.linalg.norm(j, axis=1, keepdims=True)
    a2 = float(np.sum((p[1] - p[2]) ** 2))
    b2 = float(np.sum((p[0] - p[2]) ** 2))
    c2 = float(np.sum((p[0] - p[1]) ** 2))
    ca, cb, cg = float(j[1] @ j[2]), float(j[0] @ j[2]), float(j[0] @ j[1])
    if min(a2, b2, c2) <= 0.0:
        return []
    coeffs = _grunert_coefficients(a2, b2, c2, ca, cb, cg)
    if not np.all(np.isfinite(coeffs)) or np.all(coeffs == 0.0):
        return []
    roots = np.roots(coeffs)
    sides = np.array([a2, b2, c2])
    out = []
    for root in roots:
        if abs(root.imag) > near_real * max(1.0, abs(root)):
            continue
        v = root.real
        den = 1.0 + v * v - 2.0 * v * cb
        if v <= 0.0 or den <= 0.0:
            continue
        s1 = np.sqrt(b2 / den)
        s3 = v * s1
        disc = max(s1 * s1 * (cg * cg - 1.0) + c2, 0.0)
        best = None
        for s2 in (s1 * cg + np.sqrt(disc), s1 * cg - np.sqrt(disc)):
            if s2 > 0.0:
                e = abs(s2 * s2 + s3 * s3 - 2.0 * s2 * s3 * ca - a2)
                if best is None or e < best[0]:
                    best = (e, s2)
        if best is None:
            continue
        s = np.array([s1, best[1], s3])
        # Newton's method on the three law-of-cosines equations
        for _ in range(8):
            s1_, s2_, s3_ = s
            fval = np.array([
                s2_ * s2_ + s3_ * s3_ - 2.0 * s2_ * s3_ * ca - a2,
                s1_ * s1_ + s3_ * s3_ - 2.0 * s1_ * s3_ * cb - b2,
                s1_ * s1_ + s2_ * s2_ - 2.0 * s1_ * s2_ * cg - c2,
            ])
            if np.max(np.abs(fval) / sides) < 1e-15:
                break
            jac = 2.0 * np.array([
                [0.0, s2_ - s3_ * ca, s3_ - s2_ * ca],
                [s1_ - s3_ * cb, 0.0, s3_ - s1_ * cb],
                [s1_ - s2_ * cg, s2_ - s1_ * cg, 0.0],
            ])
            try:
                step = np.linalg.solve(jac, fval)
            except np.linalg.LinAlgError:
                break
            if not np.all(np.isfinite(step)):
                break
            s = s - step
        fval = np.array([
            s[1] ** 2 + s[2] ** 2 - 2.0 * s[1] * s[2] * ca - a2,
            s[0] ** 2 + s[2] ** 2 - 2.0 * s[0] * s[2] * cb - b2,
            s[0] ** 2 + s[1] ** 2 - 2.0 * s[0] * s[1] * cg - c2,
        ])
        if np.any(s <= 0.0) or not np.all(np.isfinite(s)):
            continue
        if near_real < 1e-3 and np.max(np.abs(fval) / sides) > 1e-6:
            continue
        position, m = _absolute_orientation(p, s[:, None] * j)
        if any(np.linalg.norm(position - c) <= 1e-9 * np.sqrt(max(a2, b2, c2)) for c, _ in out):
            continue
        out.append((position, m))
    return out


def _dlt(xyz, xy_red, f):
    """Linear DLT start: (position, rotation) or None.  xyz centred (n, 3), xy_red = xy - x0."""
    scale = np.sqrt(np.mean(np.sum(xyz * xyz, axis=1)))
    if scale == 0.0:
        return None
    xn = xyz / scale
    u = -xy_red / f[:, None]
    n = xn.shape[0]
    h = np.c_[xn, np.ones(n)]
    a = np.zeros((2 * n, 12))
    a[0::2, 0:4] = h
    a[0::2, 8:12] = -u[:, 0:1] * h
    a[1::2, 4:8] = h
    a[1::2, 8:12] = -u[:, 1:2] * h
    _, _, vt = np.linalg.svd(a)
    pm = vt[-1].reshape(3, 4)
    b, pcol = pm[:, :3], pm[:, 3]
    det = np.linalg.det(b)
    if not np.isfinite(det) or abs(det) < 1e-300:
        return None
    if det < 0.0:
        b, pcol = -b, -pcol
    uu, _, vv = np.linalg.svd(b)
    m = uu @ vv
    if np.linalg.det(m) < 0.0:
        return None
    position = -np.linalg.solve(b, pcol) * scale
    return position, m


# ---------------------------------------------------------------------------- helpers
_MULTI_STARTS = 3
"""Least squares is run from this many best-scoring closed-form starts (n > 3)."""


def _candidate_triples(xy, count=4):
    """Up to ``count`` well-spread triples of image points (largest image triangles first).

    For n <= 8 all triples are ranked; otherwise those among the 8 extreme points in the
    directions 0, 45, ..., 315 deg.  Returns a list of index arrays of length 3.
    """
    n = xy.shape[0]
    if n == 3:
        return [np.arange(3)]
    if n <= 8:
        pool = np.arange(n)
    else:
        ang = np.arange(8) * np.pi / 4
        dirs = np.c_[np.cos(ang), np.sin(ang)]
        pool = np.unique(np.argmax((xy - xy.mean(axis=0)) @ dirs.T, axis=0))
        if pool.size < 3:
            pool = np.unique(np.r_[pool, np.arange(3)])
    i, j, k = np.array(list(combinations(range(pool.size), 3))).T
    a, b, c = xy[pool[i]], xy[pool[j]], xy[pool[k]]
    area = np.abs((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    order = np.argsort(-area, kind="stable")[:count]
    keep = order[area[order] >= 1e-3 * area[order[0]]] if area[order[0]] > 0 else order[:1]
    return [pool[np.array([i[t], j[t], k[t]])] for t in keep]


def _cost(xyz, xy, f, pp, w, position, m):
    prj = project_to_focal_plane(xyz, position, m, f, pp)
    r = xy - prj.xy_mm
    if not np.all(prj.in_front) or not np.all(np.isfinite(r)):
        return np.inf, r
    return float(np.sum(w * r * r)), r


def _parse_initial(func, initial, origin):
    """(position - origin, rotation) from a ResectionResult or a (position, rotation|opk) pair."""
    if isinstance(initial, ResectionResult):
        pos, rot = initial.position, initial.rotation
    else:
        try:
            pos, rot = initial
        except (TypeError, ValueError):
            raise InputError(
                f"{func}: argument 'initial' must be (position, rotation) with position (3,) and rotation "
                f"(3, 3) or (omega, phi, kappa) in radians, or a ResectionResult; found {initial!r}"
            ) from None
    pos = np.asarray(pos, dtype=float)
    rot = np.asarray(rot, dtype=float)
    if pos.shape != (3,) or not np.all(np.isfinite(pos)):
        raise InputError(f"{func}: the position of 'initial' must be 3 finite numbers, found shape {pos.shape}")
    if rot.shape == (3,):
        rot = rotation_matrix(*rot)
    if rot.shape != (3, 3) or not np.all(np.isfinite(rot)):
        raise InputError(
            f"{func}: the rotation of 'initial' must be a (3, 3) matrix or 3 angles, found shape {rot.shape}"
        )
    if np.max(np.abs(rot @ rot.T - np.eye(3))) > 1e-6 or np.linalg.det(rot) < 0.0:
        raise InputError(f"{func}: the rotation of 'initial' is not a rotation matrix (orthonormal, det +1)")
    return pos - origin, rot


def _opk_jacobian(m, h=1e-6):
    """G = d(omega, phi, kappa)/dd at d = 0 for M(d) = exp([d]x) M, by central differences."""
    g = np.empty((3, 3))
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        plus = np.array(opk_from_rotation(rotation_from_rotvec(e) @ m))
        minus = np.array(opk_from_rotation(rotation_from_rotvec(-e) @ m))
        diff = (plus - minus + np.pi) % (2.0 * np.pi) - np.pi  # kappa, omega may wrap at +-pi
        g[:, k] = diff / (2.0 * h)
    return g


def _refine(xyz, xy, f, pp, w, position, m, max_iterations, tolerance):
    """Levenberg-Marquardt on (X_c, d).  Returns position, m, iterations, converged, normal."""
    cost, r = _cost(xyz, xy, f, pp, w, position, m)
    lam = 0.0
    scale = 1.0 + float(np.mean(np.linalg.norm(xyz - position, axis=1)))
    converged = False
    it = 0
    while it < max_iterations:
        it += 1
        jac = collinearity_jacobian_exterior(xyz, position, m, f)
        jw = jac * w[:, :, None]
        normal = np.einsum("nki,nkj->ij", jw, jac)
        grad = np.einsum("nki,nk->i", jw, r)
        diag = np.diag(np.diag(normal))
        accepted = False
        while True:
            try:
                step = np.linalg.solve(normal + lam * diag, grad)
            except np.linalg.LinAlgError:
                step = np.full(6, np.nan)
            if not np.all(np.isfinite(step)):
                raise DegenerateGeometryError(
                    "space_resection: the normal matrix of the resection is singular; the control points "
                    "do not determine the orientation (collinear points or a critical configuration)"
                )
            small = (np.linalg.norm(step[:3]) <= tolerance * scale
                     and np.linalg.norm(step[3:]) <= tolerance)
            pos_new = position + step[:3]
            m_new = rotation_from_rotvec(step[3:]) @ m
            cost_new, r_new = _cost(xyz, xy, f, pp, w, pos_new, m_new)
            if cost_new <= cost or (small and np.isfinite(cost_new)):
                position, m, cost, r = pos_new, m_new, cost_new, r_new
                lam = 0.0 if lam < 1e-9 else lam / 10.0
                accepted = True
                break
            lam = 1e-6 if lam == 0.0 else lam * 10.0
            if lam > 1e12:
                break
        if not accepted:
            # no decrease even with a tiny step: at the minimum to rounding
            converged = bool(np.isfinite(cost))
            break
        if small:
            converged = True
            break
    # orthonormalise (products of increments drift by rounding only)
    u, _, vt = np.linalg.svd(m)
    m = u @ vt
    jac = collinearity_jacobian_exterior(xyz, position, m, f)
    jw = jac * w[:, :, None]
    normal = np.einsum("nki,nkj->ij", jw, jac)
    return position, m, it, converged, normal


# ---------------------------------------------------------------------------- public API
def space_resection(xyz, xy_mm, focal_length_mm, principal_point_mm=(0.0, 0.0), sigma_mm=None, initial=None,
                    max_iterations=50, tolerance=1e-10):
    """Exterior orientation of a frame image from n >= 3 control points.

    Closed-form start (Grunert's P3P, the DLT for >= 6 non-coplanar points), then
    Levenberg-Marquardt on the collinearity equations over all points; see the module
    docstring for the formulas and for the choice among the up to four solutions when n = 3.

    Parameters
    ----------
    xyz : array_like, shape (n, 3)
        Control point coordinates in metres.
    xy_mm : array_like, shape (n, 2)
        Their measured focal-plane coordinates in mm.
    focal_length_mm : float
        Principal distance f in mm.
    principal_point_mm : array_like, shape (2,), optional
        (x0, y0) in mm.
    sigma_mm : float or array_like, shape (n,) or (n, 2), optional
        Standard deviation of the image coordinates in mm.  Default None: unit weights
        (sigma = 1 mm), which makes the a posteriori ``sigma0`` an RMS residual in mm.
    initial : (position, rotation) or ResectionResult, optional
        Approximate orientation: position (3,) in metres and rotation as a (3, 3) matrix M or
        (omega, phi, kappa) in radians.  With n = 3 it selects the P3P solution (closest
        perspective centre); with n > 3 it competes with the closed-form starts.
    max_iterations : int, optional
        Least-squares iterations at most (default 50).
    tolerance : float, optional
        Convergence when the position step <= tolerance * (1 m + mean distance to the points)
        and the rotation step <= tolerance rad.  Default 1e-10.

    Returns
    -------
    ResectionResult

    Raises
    ------
    DegenerateGeometryError
        Fewer than 3 points, duplicated or collinear control points, no closed-form solution,
        an ambiguous choice among the P3P solutions with n = 3, points behind the camera, a
        singular normal matrix, or (n = 3) no convergence.
    ConvergenceError
        The least squares did not converge within ``max_iterations`` (n > 3).
    InputError
        Malformed arguments.
    """
    func = "space_resection"
    xyz = arguments.vectors(func, "xyz", xyz, 3)
    xy = arguments.vectors(func, "xy_mm", xy_mm, 2)
    if xyz.ndim != 2 or xy.ndim != 2 or xyz.shape[0] != xy.shape[0]:
        raise InputError(
            f"{func}: arguments 'xyz' (n, 3) and 'xy_mm' (n, 2) must describe the same n points, "
            f"found shapes {xyz.shape} and {xy.shape}"
        )
    if not (np.all(np.isfinite(xyz)) and np.all(np.isfinite(xy))):
        raise InputError(f"{func}: arguments 'xyz' and 'xy_mm' must be finite, found nan or inf")
    f_scalar = arguments.focal_length_mm(func, focal_length_mm)
    if f_scalar.ndim != 0:
        raise InputError(f"{func}: argument 'focal_length_mm' must be a scalar, found shape {f_scalar.shape}")
    pp = arguments.principal_point_mm(func, principal_point_mm)
    if pp.shape != (2,):
        raise InputError(f"{func}: argument 'principal_point_mm' must have shape (2,), found {pp.shape}")
    n = xyz.shape[0]
    if n < 3:
        raise DegenerateGeometryError(
            f"{func}: a resection needs at least 3 control points (6 unknowns, 2 equations each), found {n}"
        )
    if int(max_iterations) < 1:
        raise InputError(f"{func}: argument 'max_iterations' must be >= 1, found {max_iterations!r}")
    w = arguments.weights_from_sigma_mm(func, sigma_mm, n)
    f = np.full(n, float(f_scalar))

    origin = xyz.mean(axis=0)
    init = None if initial is None else _parse_initial(func, initial, origin)

    # ---- geometry checks
    xc = xyz - origin
    sv = np.linalg.svd(xc, compute_uv=False)
    extent = float(np.ptp(xyz, axis=0).max())
    pairs = cKDTree(xyz).query_pairs(r=max(1e-9 * extent, 1e-12), output_type="ndarray")
    if len(pairs):
        i, j = pairs[0]
        raise DegenerateGeometryError(
            f"{func}: control points {i} and {j} are the same point ({xyz[i].tolist()}); "
            f"{len(pairs)} duplicated pair(s) in all"
        )
    if sv[0] == 0.0 or sv[1] < 1e-6 * sv[0]:
        raise DegenerateGeometryError(
            f"{func}: the {n} control points are collinear (singular values of the centred coordinates "
            f"{sv.tolist()}); the rotation about their line is not determined"
        )
    xy_red = xy - pp
    rays = np.c_[xy_red, -f]

    # ---- closed-form starts
    triples = _candidate_triples(xy)
    triple = triples[0]
    e1, e2 = xy[triple[1]] - xy[triple[0]], xy[triple[2]] - xy[triple[0]]
    image_extent = float(np.ptp(xy, axis=0).max())
    if abs(e1[0] * e2[1] - e1[1] * e2[0]) <= 1e-12 * image_extent ** 2:
        raise DegenerateGeometryError(
            f"{func}: the {n} image points are collinear or coincide: the perspective centre lies in the plane of "
            "the control points (or the image coordinates are wrong), the orientation is not determined"
        )
    candidates = p3p_grunert(xc[triple], rays[triple], near_real=1e-4 if n == 3 else 0.05)

    note = ""
    chosen = None
    if n == 3:
        start = "p3p"
        if not candidates:
            raise DegenerateGeometryError(
                f"{func}: Grunert's three-point solution has no real solution for these 3 points "
                "(inconsistent image coordinates or a degenerate configuration)"
            )
        k = len(candidates)
        listing = "; ".join(
            f"#{i}: X_c = {np.round(p + origin, 3).tolist()}, "
            f"tilt {np.degrees(np.arccos(np.clip(m[2, 2], -1, 1))):.2f} deg"
            for i, (p, m) in enumerate(candidates)
        )
        if init is not None:
            dist = np.array([np.linalg.norm(p - init[0]) for p, _ in candidates])
            order = np.argsort(dist)
            chosen = int(order[0])
            if k > 1:
                gap = float(np.linalg.norm(candidates[order[0]][0] - candidates[order[1]][0]))
                if dist[order[1]] - dist[order[0]] < 0.1 * gap:
                    raise DegenerateGeometryError(
                        f"{func}: with exactly 3 control points the resection has {k} solutions ({listing}) and "
                        f"'initial' is about equally close to #{order[0]} and #{order[1]}; give a better "
                        "'initial' or more control points"
                    )
            note = (f"3 control points give up to 4 solutions; found {k} ({listing}); chose #{chosen}, "
                    "the one closest to 'initial'")
        else:
            zmax = float(xc[:, 2].max())
            above = [i for i, (p, _) in enumerate(candidates) if p[2] > zmax]
            if not above:
                raise DegenerateGeometryError(
                    f"{func}: with exactly 3 control points the resection has {k} solutions ({listing}), none "
                    "with the camera above the points; pass 'initial' to choose one"
                )
            tilts = np.array([np.arccos(np.clip(candidates[i][1][2, 2], -1.0, 1.0)) for i in above])
            order = np.argsort(tilts)
            chosen = above[int(order[0])]
            if len(above) > 1 and tilts[order[1]] - tilts[order[0]] < 0.01:
                raise DegenerateGeometryError(
                    f"{func}: with exactly 3 control points the resection has {k} solutions ({listing}); "
                    f"#{above[order[0]]} and #{above[order[1]]} both lie above the points with nearly the same "
                    "tilt, so the choice is ambiguous; pass 'initial' or add control points"
                )
            note = (f"3 control points give up to 4 solutions; found {k} ({listing}); chose #{chosen}: camera "
                    "above the highest control point and optical axis closest to the vertical")
        pos0, m0 = candidates[chosen]
    else:
        starts = [(p, m, "p3p", i) for i, (p, m) in enumerate(candidates)]
        for other in triples[1:]:
            starts += [(p, m, "p3p", None)
                       for p, m in p3p_grunert(xc[other], rays[other], near_real=0.05)]
        if n >= 6 and sv[2] > 1e-2 * sv[0]:
            dlt = _dlt(xc, xy_red, f)
            if dlt is not None:
                starts.append((dlt[0], dlt[1], "dlt", None))
        if init is not None:
            starts.append((init[0], init[1], "initial", None))
        costs = np.array([_cost(xc, xy, f, pp, w, p, m)[0] for p, m, _, _ in starts]) if starts else np.array([])
        if not np.any(np.isfinite(costs)):
            raise DegenerateGeometryError(
                f"{func}: no start solution (P3P of {len(triples)} triples"
                + (", DLT" if n >= 6 else "") + (", 'initial'" if init is not None else "")
                + f") has all {n} control points in front of the camera"
            )
        # least squares from the best few starts; keep the lowest final cost (local minima exist)
        order = [int(i) for i in np.argsort(costs) if np.isfinite(costs[i])][:_MULTI_STARTS]
        best = None
        for i in order:
            pos0, m0, start_i, chosen_i = starts[i]
            try:
                out = _refine(xc, xy, f, pp, w, pos0, m0, int(max_iterations), float(tolerance))
            except DegenerateGeometryError:
                continue
            final = _cost(xc, xy, f, pp, w, out[0], out[1])[0]
            if best is None or (out[3] and not best[0][3]) or (out[3] == best[0][3] and final < best[1]):
                best = (out, final, start_i, chosen_i)
        if best is None:
            raise DegenerateGeometryError(
                f"{func}: the least squares failed from every start: the normal matrix is singular"
            )
        (position, m, it, converged, normal), _, start, chosen = best
        note = (f"started from {start}" + (f" candidate #{chosen} of {len(candidates)} (triple {triple.tolist()})"
                                           if start == "p3p" and chosen is not None else "")
                + f"; least squares from the best {len(order)} of {len(starts)} closed-form starts, kept the "
                "lowest cost")
    if n == 3:
        position, m, it, converged, normal = _refine(xc, xy, f, pp, w, pos0, m0, int(max_iterations),
                                                     float(tolerance))
    if not converged:
        if n == 3:
            raise DegenerateGeometryError(
                f"{func}: the least squares with exactly 3 control points did not converge in {it} iterations; "
                f"the configuration is (near-)critical. {note}"
            )
        raise ConvergenceError(f"{func}: the least squares did not converge in {it} iterations ({note})")
    cost, r = _cost(xc, xy, f, pp, w, position, m)
    if not np.isfinite(cost):
        raise DegenerateGeometryError(f"{func}: the solution has control points behind the camera")
    dsc = 1.0 / np.sqrt(np.diag(normal))
    cond = np.linalg.cond(normal * dsc[:, None] * dsc[None, :])
    if not np.isfinite(cond) or cond > 1e12:
        raise DegenerateGeometryError(
            f"{func}: the normal matrix is (nearly) singular (scaled condition number {cond:.3g}): the control "
            "points and the perspective centre are in a critical configuration (e.g. the camera on the "
            "'danger cylinder' of 3 points, or image points on a line)"
        )
    cofactor = np.linalg.inv(normal)
    cofactor = 0.5 * (cofactor + cofactor.T)
    redundancy = 2 * n - 6
    v = -r
    sigma0 = float(np.sqrt(np.sum(w * v * v) / redundancy)) if redundancy > 0 else 1.0
    cov_rv = sigma0 ** 2 * cofactor
    t = np.eye(6)
    t[3:, 3:] = _opk_jacobian(m)
    cof = t @ cofactor @ t.T
    cof = 0.5 * (cof + cof.T)
    return ResectionResult(
        position=position + origin,
        rotation=m,
        opk_rad=np.array(opk_from_rotation(m)),
        covariance=sigma0 ** 2 * cof,
        cofactor=cof,
        covariance_rotvec=cov_rv,
        sigma0=sigma0,
        residuals_mm=v,
        iterations=it,
        redundancy=redundancy,
        start=start,
        candidates=[(p + origin, mm) for p, mm in candidates],
        chosen=chosen,
        note=note,
    )
