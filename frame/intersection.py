"""Space intersection: object points from image rays of oriented frame images.

Two steps, both vectorised over all observations:

1. **Linear start** (closest point to all rays).  Observation k of a point gives the ray
   X = C_k + s d_k with the unit direction d_k = M_k^T (x - x0, y - y0, -f) / |.| (see
   :func:`frame.collinearity.image_ray`).  The point minimising the sum of squared distances to
   its rays solves the 3 x 3 system

       [sum_k (I - d_k d_k^T)] X = sum_k (I - d_k d_k^T) C_k.

   For two rays meeting at angle theta the smallest eigenvalue of the matrix on the left is
   1 - cos(theta); rays are declared parallel when it falls below 1 - cos(min_angle_rad).

2. **Gauss-Newton on the collinearity equations** (course chapter, "Space Intersection"):
   with the chapter's 2 x 3 matrix A_k (:func:`frame.collinearity.collinearity_jacobian_point`),
   b_k = observed - computed image coordinates and weights P_k = diag(1/sigma_x^2, 1/sigma_y^2),

       Delta = (sum_k A_k^T P_k A_k)^-1 (sum_k A_k^T P_k b_k),   X <- X + Delta,

   iterated to convergence.  The cofactor matrix of the point is Q = (A^T P A)^-1 and its
   covariance sigma0^2 Q, with the a posteriori sigma0^2 = v^T P v / (2m - 3) when the
   redundancy 2m - 3 > 0 (m rays), else the a priori sigma0 = 1.

Units: image coordinates and their sigmas in mm, object space in metres.  Residuals are
v = computed - observed (the chapter's L = l + v: adjusted observation = measured + v).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import arguments
from .errors import ConvergenceError, DegenerateGeometryError, InputError
from .intersection_kernel import UPPER
from .intersection_kernel import linear_sums, linearize

__all__ = [
    "IntersectionResult",
    "BulkIntersectionResult",
    "space_intersection",
    "intersect_points",
    "STATUS_OK",
    "STATUS_TOO_FEW_RAYS",
    "STATUS_PARALLEL_RAYS",
    "STATUS_BEHIND_CAMERA",
    "STATUS_NOT_CONVERGED",
    "STATUS_NAMES",
]

STATUS_OK = 0
"""The point was intersected (and, if iterations were asked for, Gauss-Newton converged)."""
STATUS_TOO_FEW_RAYS = 1
"""Fewer than two observations of the point."""
STATUS_PARALLEL_RAYS = 2
"""All rays of the point are (nearly) parallel: intersection angle below ``min_angle_rad``."""
STATUS_BEHIND_CAMERA = 3
"""The rays meet behind at least one of the cameras (W >= 0): diverging rays or a blunder."""
STATUS_NOT_CONVERGED = 4
"""Gauss-Newton did not reach the tolerance within the iterations; ``xyz`` holds the last estimate."""
STATUS_NAMES = {
    STATUS_OK: "ok",
    STATUS_TOO_FEW_RAYS: "too few rays",
    STATUS_PARALLEL_RAYS: "parallel rays",
    STATUS_BEHIND_CAMERA: "behind camera",
    STATUS_NOT_CONVERGED: "not converged",
}


@dataclass
class IntersectionResult:
    """Result of :func:`space_intersection` for one point.

    Attributes
    ----------
    xyz : ndarray, shape (3,)
        Adjusted object point in metres.
    covariance : ndarray, shape (3, 3)
        sigma0^2 (A^T P A)^-1 in m^2 (a posteriori sigma0 if ``redundancy > 0``, else 1).
    cofactor : ndarray, shape (3, 3)
        (A^T P A)^-1 in m^2: the covariance for the a priori sigma0 = 1.
    sigma0 : float
        sqrt(v^T P v / redundancy) if ``redundancy > 0`` else 1.0 (a priori).
    residuals_mm : ndarray, shape (m, 2)
        v = computed - observed image coordinates in mm.
    iterations : int
        Gauss-Newton iterations performed.
    redundancy : int
        2m - 3.
    max_intersection_angle_rad : float
        Largest angle between two of the rays.
    """

    xyz: np.ndarray
    covariance: np.ndarray
    cofactor: np.ndarray
    sigma0: float
    residuals_mm: np.ndarray
    iterations: int
    redundancy: int
    max_intersection_angle_rad: float


@dataclass
class BulkIntersectionResult:
    """Result of :func:`intersect_points`.

    Attributes
    ----------
    xyz : ndarray, shape (n_points, 3)
        Object points in metres; nan for status TOO_FEW_RAYS, PARALLEL_RAYS, BEHIND_CAMERA.
    status : ndarray of int8, shape (n_points,)
        One of the ``STATUS_*`` codes of the module (``STATUS_NAMES`` maps them to text).
    n_rays : ndarray of int, shape (n_points,)
        Number of observations of each point.
    covariance : ndarray, shape (n_points, 3, 3)
        A priori covariance (A^T P A)^-1 in m^2 (sigma0 = 1 with the given ``sigma_mm``);
        nan where ``xyz`` is nan.
    rms_residual_mm : ndarray, shape (n_points,)
        sqrt(sum(vx^2 + vy^2) / (2 m)) over the m observations of each point, in mm.
    iterations : int
        Gauss-Newton iterations performed (the same for all points).
    """

    xyz: np.ndarray
    status: np.ndarray
    n_rays: np.ndarray
    covariance: np.ndarray
    rms_residual_mm: np.ndarray
    iterations: int

    @property
    def ok(self) -> np.ndarray:
        """Boolean mask, status == STATUS_OK."""
        return self.status == STATUS_OK

    @property
    def usable(self) -> np.ndarray:
        """Boolean mask of points with coordinates: STATUS_OK or STATUS_NOT_CONVERGED (an
        approximation good enough to start an adjustment from)."""
        return (self.status == STATUS_OK) | (self.status == STATUS_NOT_CONVERGED)


# ---------------------------------------------------------------------------- helpers
def _symmetric_3x3(s: np.ndarray) -> np.ndarray:
    """Full stack (n, 3, 3) from the 6 upper components (6, n) in the order 00, 11, 22, 01, 02, 12."""
    out = np.empty((s.shape[1], 3, 3))
    for k, (i, j) in enumerate(UPPER):
        out[:, i, j] = s[k]
        out[:, j, i] = s[k]
    return out




def _smallest_eigenvalue_3x3(s: np.ndarray) -> np.ndarray:
    """Smallest eigenvalue of symmetric 3 x 3 matrices given by their upper components (6, n).

    Closed form (trigonometric solution of the characteristic cubic): with q = tr(A) / 3,
    p = sqrt(tr((A - q I)^2) / 6) and B = (A - q I) / p, the eigenvalues are
    q + 2 p cos(phi + 2 pi k / 3), phi = arccos(det(B) / 2) / 3; the smallest is k = 1.
    Its absolute error is a few eps * |A| (as for a LAPACK symmetric eigensolver) when the
    smallest eigenvalue is simple, growing to about sqrt(eps) * |A| when the two smallest
    coincide (arccos near 1).  For the sums of I - d d^T of the parallel-ray test that case
    cannot reach the threshold: their eigenvalues are at most m and add up to 2 m, so the two
    smallest add up to at least m.
    """
    a00, a11, a22, a01, a02, a12 = s
    q = (a00 + a11 + a22) / 3.0
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p2 = (b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * (a01 * a01 + a02 * a02 + a12 * a12)) / 6.0
    p = np.sqrt(p2)
    safe = np.where(p > 0.0, p, 1.0)  # p = 0: A = q I, all eigenvalues q
    det_b = (b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02)
             + a02 * (a01 * a12 - b11 * a02)) / (safe * safe * safe)
    phi = np.arccos(np.clip(0.5 * det_b, -1.0, 1.0)) / 3.0
    return q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)


def _solve_symmetric_3x3(s: np.ndarray, r: np.ndarray):
    """Solve A x = r for symmetric 3 x 3 A given by its upper components (6, n), r (3, n).

    Cramer's rule with the adjugate (A symmetric: adj(A) symmetric).  Returns (x (3, n), det (n,)).
    """
    a00, a11, a22, a01, a02, a12 = s
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    det = a00 * c00 + a01 * c01 + a02 * c02
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        x = np.stack([(c00 * r[0] + c01 * r[1] + c02 * r[2]) * inv,
                      (c01 * r[0] + c11 * r[1] + c12 * r[2]) * inv,
                      (c02 * r[0] + c12 * r[1] + c22 * r[2]) * inv])
    return x, det


def _inverse_symmetric_3x3(a: np.ndarray) -> np.ndarray:
    """Inverses of a stack (n, 3, 3) of symmetric matrices by the adjugate; nan where singular."""
    s = np.stack([a[:, i, j] for i, j in UPPER])
    eye = np.eye(3)
    cols = [_solve_symmetric_3x3(s, np.broadcast_to(e[:, None], (3, a.shape[0])))[0] for e in eye]
    out = np.moveaxis(np.array(cols), 0, -1).transpose(1, 0, 2)  # (n, 3 rows, 3 cols)
    out[~np.all(np.isfinite(out), axis=(1, 2))] = np.nan
    return out


def _per_obs(func, name, arr, n_obs, trailing, image_index):
    """Broadcast a per-observation array, or pick a per-image one with ``image_index``, to
    shape (n_obs,) + trailing."""
    arr = np.asarray(arr, dtype=float)
    if image_index is not None and arr.ndim == len(trailing) + 1:
        if image_index.size and int(np.max(image_index)) >= arr.shape[0]:
            raise InputError(
                f"{func}: 'image_index' refers to image {int(np.max(image_index))} but argument "
                f"{name!r} has only {arr.shape[0]} images"
            )
        arr = arr[image_index]
    try:
        return np.broadcast_to(arr, (n_obs,) + trailing)
    except ValueError:
        raise InputError(
            f"{func}: argument {name!r} must broadcast to shape {(n_obs,) + trailing}, found shape {arr.shape}"
        ) from None


def _take(rows, keep):
    """Original observation indices ``rows`` (an array, or slice(None) for all) restricted to ``keep``."""
    return keep if isinstance(rows, slice) else rows[keep]


def _core(point_index, n_points, xy, pos, rot, f, pp, w, iterations, tolerance, min_angle_rad):
    """Linear start + Gauss-Newton for all points.  Inputs are per observation, validated.

    Works on 1-D component arrays (one per coordinate or matrix element, contiguous).  The
    linear start and each Gauss-Newton linearisation are one compiled pass over the observations
    (:mod:`frame.intersection_kernel`; without a compiler, the same sums from the generated
    symbolic equations).  The 3 x 3 systems are solved in
    closed form.  The observation arrays are compressed only when points drop out (behind a
    camera, singular).  Returns ``v`` (n_obs, 2) and the rays ``d`` (n_obs, 3) as views.
    """
    n_obs = xy.shape[0]
    n_rays = np.bincount(point_index, minlength=n_points)
    status = np.zeros(n_points, dtype=np.int8)
    status[n_rays < 2] = STATUS_TOO_FEW_RAYS

    origin = pos.mean(axis=0) if n_obs else np.zeros(3)
    # per-observation components, shape (k, n_obs): rows of M, centred centres (keeps the
    # normal equations well scaled for UTM-size coordinates), reduced image coordinates, ...
    m = np.ascontiguousarray(rot.reshape(n_obs, 9).T)
    c = np.ascontiguousarray((pos - origin).T)
    xr = np.ascontiguousarray((xy - pp).T)
    fo = np.ascontiguousarray(f, dtype=float)
    wo = np.ascontiguousarray(w.T)
    xyo = np.ascontiguousarray(xy.T)
    ppo = np.ascontiguousarray(pp.T)

    n_lin, t_lin, d = linear_sums(point_index, n_points, m, c, xr, fo)

    cand = status == STATUS_OK
    threshold = 2.0 * np.sin(0.5 * min_angle_rad) ** 2  # = 1 - cos(min_angle), accurately
    lam_min = np.full(n_points, -np.inf)
    lam_min[cand] = _smallest_eigenvalue_3x3(n_lin[:, cand])
    status[cand & (lam_min < threshold)] = STATUS_PARALLEL_RAYS

    xyz = np.full((3, n_points), np.nan)
    good = status == STATUS_OK
    xyz[:, good] = _solve_symmetric_3x3(n_lin[:, good], t_lin[:, good])[0]

    converged = np.zeros(n_points, dtype=bool)
    normal = np.full((6, n_points), np.nan)
    v = np.full((2, n_obs), np.nan)
    tol = None
    it = 0
    # the observations of the active points: original indices and their components
    active = status == STATUS_OK
    rows = np.flatnonzero(active[point_index])
    if rows.size == n_obs:  # the usual case: every observation takes part, no copies
        rows, pi, m_o, c_o, f_o, w_o, xy_o, pp_o = slice(None), point_index, m, c, fo, wo, xyo, ppo
    else:
        pi, m_o, c_o, f_o, w_o, xy_o, pp_o = (point_index[rows], m[:, rows], c[:, rows], fo[rows], wo[:, rows],
                                              xyo[:, rows], ppo[:, rows])
    while True:
        behind_obs, normal_now, rhs, length, v_now = linearize(pi, xyz, m_o, c_o, f_o, w_o, xy_o, pp_o)
        if behind_obs.any():  # rays meeting behind a camera (W >= 0): drop the point
            behind = np.zeros(n_points, dtype=bool)
            behind[pi[behind_obs]] = True
            behind &= active
            status[behind] = STATUS_BEHIND_CAMERA
            active &= ~behind
            keep = np.flatnonzero(~behind[pi])
            rows, pi, m_o, c_o, f_o, w_o, xy_o, pp_o = (_take(rows, keep), pi[keep], m_o[:, keep], c_o[:, keep], f_o[keep],
                                                        w_o[:, keep], xy_o[:, keep], pp_o[:, keep])
            # the sums included the other rays of the dropped points: again without them
            _, normal_now, rhs, length, v_now = linearize(pi, xyz, m_o, c_o, f_o, w_o, xy_o, pp_o)
        if tol is None:
            # mean ray length of each point, for the relative convergence tolerance
            tol = tolerance * (1.0 + length / np.maximum(n_rays, 1))
        v[:, rows] = v_now
        normal[:, active] = normal_now[:, active]
        if it >= iterations or not np.any(active) or np.all(converged[active]):
            break
        step = np.zeros((3, n_points))
        na = normal[:, active]
        step_a, _ = _solve_symmetric_3x3(na, rhs[:, active])
        scale = na[0] + na[1] + na[2]
        with np.errstate(invalid="ignore"):
            ill = ~(_smallest_eigenvalue_3x3(na) > 1e-15 * scale)  # condition number above about 1e15
        step_a[:, ill] = np.nan
        step[:, active] = step_a
        singular = active & ~np.all(np.isfinite(step), axis=0)
        if np.any(singular):
            status[singular] = STATUS_PARALLEL_RAYS
            active &= ~singular
            keep = np.flatnonzero(active[pi])
            rows, pi, m_o, c_o, f_o, w_o, xy_o, pp_o = (_take(rows, keep), pi[keep], m_o[:, keep], c_o[:, keep], f_o[keep],
                                                        w_o[:, keep], xy_o[:, keep], pp_o[:, keep])
        xyz[:, active] += step[:, active]
        step[:, ~active] = 0.0
        converged = np.sqrt(step[0] * step[0] + step[1] * step[1] + step[2] * step[2]) <= tol
        it += 1
    if iterations > 0:
        status[(status == STATUS_OK) & ~converged] = STATUS_NOT_CONVERGED

    valid = (status == STATUS_OK) | (status == STATUS_NOT_CONVERGED)
    xyz = xyz.T.copy()
    xyz[~valid] = np.nan
    xyz[valid] += origin
    normal = _symmetric_3x3(normal)
    normal[~valid] = np.nan
    return xyz, status, n_rays, normal, v.T, it, d.T  # (n_obs, 2) and (n_obs, 3) views


def _prepare(func, xy_mm, positions, rotations, focal_length_mm, principal_point_mm, sigma_mm,
             image_index=None):
    xy = arguments.vectors(func, "xy_mm", xy_mm, 2)
    if xy.ndim != 2:
        raise InputError(f"{func}: argument 'xy_mm' must have shape (m, 2), found shape {xy.shape}")
    n_obs = xy.shape[0]
    if not np.all(np.isfinite(xy)):
        raise InputError(f"{func}: argument 'xy_mm' must be finite, found nan or inf")
    arguments.vectors(func, "positions", positions, 3)
    arguments.rotation_matrices(func, "rotations", rotations)
    pos = np.ascontiguousarray(_per_obs(func, "positions", positions, n_obs, (3,), image_index))
    rot = np.ascontiguousarray(_per_obs(func, "rotations", rotations, n_obs, (3, 3), image_index))
    f = arguments.focal_length_mm(func, focal_length_mm)
    f = _per_obs(func, "focal_length_mm", f, n_obs, (), image_index)
    pp = arguments.principal_point_mm(func, principal_point_mm)
    pp = _per_obs(func, "principal_point_mm", pp, n_obs, (2,), image_index)
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(rot))):
        raise InputError(f"{func}: arguments 'positions' and 'rotations' must be finite, found nan or inf")
    w = arguments.weights_from_sigma_mm(func, sigma_mm, n_obs)
    return xy, pos, rot, f, pp, w


# ---------------------------------------------------------------------------- public API
def space_intersection(xy_mm, positions, rotations, focal_length_mm, principal_point_mm=(0.0, 0.0),
                       sigma_mm=None, max_iterations=20, tolerance=1e-10, min_angle_rad=1e-6):
    """Intersect one object point from its images in two or more oriented frame images.

    Linear closest-point start, then Gauss-Newton on the collinearity equations with the
    chapter's A matrix and weights P = 1/sigma^2 (see the module docstring for the formulas).

    Parameters
    ----------
    xy_mm : array_like, shape (m, 2)
        Measured focal-plane coordinates of the point in the m images, mm.
    positions : array_like, shape (m, 3)
        Perspective centres in metres.
    rotations : array_like, shape (m, 3, 3)
        Object-to-image rotations M of the images.
    focal_length_mm : float or array_like, shape (m,)
    principal_point_mm : array_like, shape (2,) or (m, 2), optional
    sigma_mm : float or array_like, shape (m,) or (m, 2), optional
        Standard deviation of the image coordinates in mm.  Default None: unit weights, i.e.
        sigma = 1 mm, which makes the a posteriori ``sigma0`` an RMS residual in mm.
    max_iterations : int, optional
        Gauss-Newton iterations at most (default 20).
    tolerance : float, optional
        Convergence when |Delta| <= tolerance * (1 m + mean ray length).  Default 1e-10.
    min_angle_rad : float, optional
        Rays meeting at less than this angle count as parallel.  Default 1e-6 rad.

    Returns
    -------
    IntersectionResult

    Raises
    ------
    DegenerateGeometryError
        Fewer than 2 rays, (nearly) parallel rays, rays that meet behind a camera, or a
        singular normal matrix.
    ConvergenceError
        Gauss-Newton did not converge within ``max_iterations``.
    InputError
        Malformed arguments.
    """
    func = "space_intersection"
    if int(max_iterations) < 1:
        raise InputError(f"{func}: argument 'max_iterations' must be >= 1, found {max_iterations!r}")
    xy, pos, rot, f, pp, w = _prepare(func, xy_mm, positions, rotations, focal_length_mm,
                                      principal_point_mm, sigma_mm)
    m = xy.shape[0]
    if m < 2:
        raise DegenerateGeometryError(
            f"{func}: a point needs at least 2 rays (images) to be intersected, found {m}"
        )
    index = np.zeros(m, dtype=np.intp)
    xyz, status, _, normal, v, it, d = _core(index, 1, xy, pos, rot, f, pp, w, int(max_iterations),
                                             float(tolerance), float(min_angle_rad))
    cross = np.linalg.norm(np.cross(d[:, None, :], d[None, :, :]), axis=-1)
    dots = np.einsum("ik,jk->ij", d, d)
    max_angle = float(np.max(np.arctan2(cross, dots)))
    st = int(status[0])
    if st == STATUS_PARALLEL_RAYS:
        raise DegenerateGeometryError(
            f"{func}: the {m} rays are (nearly) parallel: largest intersection angle {max_angle:.3g} rad, "
            f"below min_angle_rad = {min_angle_rad:g}; the point's distance is not determined"
        )
    if st == STATUS_BEHIND_CAMERA:
        raise DegenerateGeometryError(
            f"{func}: the {m} rays meet behind at least one camera (W >= 0): diverging rays, a blunder "
            "in the image coordinates or wrong orientations"
        )
    if st == STATUS_NOT_CONVERGED:
        raise ConvergenceError(f"{func}: Gauss-Newton did not converge in {max_iterations} iterations")
    n = normal[0]
    cond = np.linalg.cond(n)
    if not np.isfinite(cond) or cond > 1e15:
        raise DegenerateGeometryError(
            f"{func}: the normal matrix A^T P A is singular (condition number {cond:.3g}); "
            "the geometry does not determine the point"
        )
    cofactor = np.linalg.inv(n)
    cofactor = 0.5 * (cofactor + cofactor.T)
    redundancy = 2 * m - 3
    if redundancy > 0:
        sigma0 = float(np.sqrt(np.sum(w * v * v) / redundancy))
    else:
        sigma0 = 1.0
    return IntersectionResult(
        xyz=xyz[0],
        covariance=sigma0 ** 2 * cofactor,
        cofactor=cofactor,
        sigma0=sigma0,
        residuals_mm=np.ascontiguousarray(v),
        iterations=it,
        redundancy=redundancy,
        max_intersection_angle_rad=max_angle,
    )


def intersect_points(point_index, xy_mm, positions, rotations, focal_length_mm, principal_point_mm=(0.0, 0.0),
                     sigma_mm=None, n_points=None, image_index=None, iterations=5, tolerance=1e-10,
                     min_angle_rad=1e-6):
    """Intersect many object points at once (initial values of tie points in a block).

    For every point, the linear closest point to its rays, then ``iterations`` Gauss-Newton
    steps of the collinearity equations (formulas in the module docstring), all vectorised:
    the 3 x 3 normal matrices of all points are accumulated in one compiled pass over the
    observations (``np.bincount`` sums without a compiler) and solved in closed form.  Every
    point takes the same number of steps (until all have converged).  Instead of raising, each
    point gets a status code.

    Parameters
    ----------
    point_index : array_like of int, shape (n_obs,)
        Index (0 .. n_points - 1) of the point of each observation.
    xy_mm : array_like, shape (n_obs, 2)
        Measured focal-plane coordinates in mm.
    positions : array_like, shape (n_obs, 3), or (n_images, 3) with ``image_index``
        Perspective centres in metres.
    rotations : array_like, shape (n_obs, 3, 3), or (n_images, 3, 3) with ``image_index``
        Object-to-image rotations M.
    focal_length_mm : float or array_like, shape (n_obs,) or (n_images,) with ``image_index``
    principal_point_mm : array_like, shape (2,), (n_obs, 2) or (n_images, 2), optional
    sigma_mm : float or array_like, shape (n_obs,) or (n_obs, 2), optional
        Image-coordinate standard deviations in mm; default 1 (unit weights).
    n_points : int, optional
        Number of points; default ``max(point_index) + 1``.
    image_index : array_like of int, shape (n_obs,), optional
        If given, ``positions``, ``rotations`` (and per-image focal lengths and principal
        points) are per image and are picked for each observation with this index.
    iterations : int, optional
        Gauss-Newton iterations after the linear start (default 5; 0 = linear only).
    tolerance : float, optional
        A point has converged when its last step |Delta| <= tolerance * (1 m + mean ray length).
    min_angle_rad : float, optional
        Parallel-ray threshold, see the module docstring.  Default 1e-6 rad.

    Returns
    -------
    BulkIntersectionResult
        Per-point coordinates, status codes (``result.ok`` is the boolean mask), ray counts,
        a priori covariances and RMS residuals.
    """
    func = "intersect_points"
    pidx = np.asarray(point_index)
    if pidx.ndim != 1 or not (np.issubdtype(pidx.dtype, np.integer) or pidx.size == 0):
        raise InputError(f"{func}: argument 'point_index' must be a 1-D integer array, found {pidx.dtype} {pidx.shape}")
    pidx = pidx.astype(np.intp)
    if pidx.size and pidx.min() < 0:
        raise InputError(f"{func}: argument 'point_index' must be >= 0, found {int(pidx.min())}")
    if n_points is None:
        n_points = int(pidx.max()) + 1 if pidx.size else 0
    n_points = int(n_points)
    if pidx.size and pidx.max() >= n_points:
        raise InputError(f"{func}: 'point_index' has {int(pidx.max())}, but n_points = {n_points}")
    iidx = None
    if image_index is not None:
        iidx = np.asarray(image_index)
        if iidx.shape != pidx.shape or not np.issubdtype(iidx.dtype, np.integer):
            raise InputError(
                f"{func}: argument 'image_index' must be an integer array of shape {pidx.shape}, "
                f"found {iidx.dtype} {iidx.shape}"
            )
        if iidx.size and iidx.min() < 0:
            raise InputError(f"{func}: argument 'image_index' must be >= 0, found {int(iidx.min())}")
    if int(iterations) < 0:
        raise InputError(f"{func}: argument 'iterations' must be >= 0, found {iterations!r}")
    xy, pos, rot, f, pp, w = _prepare(func, xy_mm, positions, rotations, focal_length_mm,
                                      principal_point_mm, sigma_mm, image_index=iidx)
    if xy.shape[0] != pidx.shape[0]:
        raise InputError(
            f"{func}: 'xy_mm' has {xy.shape[0]} observations but 'point_index' has {pidx.shape[0]}"
        )
    xyz, status, n_rays, normal, v, it, _ = _core(pidx, n_points, xy, pos, rot, f, pp, w, int(iterations),
                                                  float(tolerance), float(min_angle_rad))
    cov = np.full((n_points, 3, 3), np.nan)
    valid = np.all(np.isfinite(normal), axis=(1, 2))
    if np.any(valid):
        cov[valid] = _inverse_symmetric_3x3(normal[valid])
    vv = np.where(np.isfinite(v), v, 0.0)
    ss = np.bincount(pidx, weights=np.sum(vv * vv, axis=1), minlength=n_points)
    with np.errstate(invalid="ignore", divide="ignore"):
        rms = np.sqrt(ss / (2.0 * n_rays))
    rms[~valid] = np.nan
    return BulkIntersectionResult(xyz=xyz, status=status, n_rays=n_rays, covariance=cov,
                                  rms_residual_mm=rms, iterations=it)
