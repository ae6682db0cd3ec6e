"""Tests of frame.intersection: truth recovery, covariance against Monte Carlo, degenerate cases."""

import numpy as np
import pytest

from frame.collinearity import collinearity_jacobian_point, project_to_focal_plane
from frame.errors import DegenerateGeometryError, InputError
from frame.intersection import (
    STATUS_BEHIND_CAMERA,
    STATUS_NOT_CONVERGED,
    STATUS_OK,
    STATUS_PARALLEL_RAYS,
    STATUS_TOO_FEW_RAYS,
    intersect_points,
    space_intersection,
)
from frame.rotation import rotation_matrix

F = 100.0


def ground_points(rng, n):
    return np.c_[rng.uniform(150, 450, (n, 2)), rng.uniform(-30, 60, n)]


def observe(xyz, positions, rotations, f=F):
    """All points in all images: (point_index, image_index, xy_mm)."""
    n, m = len(xyz), len(positions)
    pi = np.repeat(np.arange(n), m)
    ii = np.tile(np.arange(m), n)
    xy = project_to_focal_plane(xyz[pi], positions[ii], rotations[ii], f).xy_mm
    return pi, ii, xy


def test_stereo_pair_noise_free(four_images, rng):
    positions, rotations, f = four_images
    truth = ground_points(rng, 20)
    for x in truth:
        xy = project_to_focal_plane(x, positions[:2], rotations[:2], f).xy_mm
        res = space_intersection(xy, positions[:2], rotations[:2], f)
        np.testing.assert_allclose(res.xyz, x, atol=1e-6)
        assert res.redundancy == 1
        np.testing.assert_allclose(res.residuals_mm, 0.0, atol=1e-9)
        assert res.iterations <= 3


def test_four_images_noise_free_large_coordinates(four_images, rng):
    positions, rotations, f = four_images
    offset = np.array([512345.0, 5123456.0, 300.0])  # UTM-sized coordinates
    truth = ground_points(rng, 10) + offset
    for x in truth:
        xy = project_to_focal_plane(x, positions + offset, rotations, f).xy_mm
        res = space_intersection(xy, positions + offset, rotations, f, sigma_mm=0.003)
        np.testing.assert_allclose(res.xyz, x, rtol=0, atol=1e-6)
        assert res.max_intersection_angle_rad > 0.3


def test_noisy_within_predicted_sigma(four_images, rng):
    positions, rotations, f = four_images
    sigma = 0.004  # mm
    truth = ground_points(rng, 50)
    z = []
    for x in truth:
        xy = project_to_focal_plane(x, positions, rotations, f).xy_mm + rng.normal(0, sigma, (4, 2))
        res = space_intersection(xy, positions, rotations, f, sigma_mm=sigma)
        z.append((res.xyz - x) / np.sqrt(np.diag(res.cofactor)))
        assert res.redundancy == 5
        np.testing.assert_allclose(res.covariance, res.sigma0 ** 2 * res.cofactor)
    z = np.array(z)
    assert np.all(np.abs(z) < 4.5)
    assert 0.7 < np.std(z) < 1.3


def test_covariance_against_monte_carlo(four_images, rng):
    positions, rotations, f = four_images
    sigma = 0.005
    x = np.array([300.0, 290.0, 20.0])
    xy0 = project_to_focal_plane(x, positions, rotations, f).xy_mm
    trials = 500
    est = np.empty((trials, 3))
    s0 = np.empty(trials)
    for k in range(trials):
        res = space_intersection(xy0 + rng.normal(0, sigma, xy0.shape), positions, rotations, f, sigma_mm=sigma)
        est[k] = res.xyz
        s0[k] = res.sigma0
    predicted = np.sqrt(np.diag(space_intersection(xy0, positions, rotations, f, sigma_mm=sigma).cofactor))
    spread = est.std(axis=0, ddof=1)
    np.testing.assert_allclose(spread / predicted, 1.0, atol=0.15)
    assert abs(np.mean(s0 ** 2) - 1.0) < 0.15  # E[sigma0^2] = 1 with the true sigma
    assert np.all(np.abs(est.mean(axis=0) - x) < 4 * predicted / np.sqrt(trials))  # no visible bias


def test_bulk_matches_single(four_images, rng):
    positions, rotations, f = four_images
    truth = ground_points(rng, 300)
    pi, ii, xy = observe(truth, positions, rotations, f)
    xy_noisy = xy + rng.normal(0, 0.003, xy.shape)
    # drop some observations so that points have 2, 3 or 4 rays
    keep = rng.uniform(size=len(pi)) > 0.25
    keep[::4] = True
    keep[1::4] = True
    bulk = intersect_points(pi[keep], xy_noisy[keep], positions, rotations, f, image_index=ii[keep],
                            sigma_mm=0.003, iterations=10)
    assert bulk.ok.all()
    per_obs = intersect_points(pi[keep], xy_noisy[keep], positions[ii[keep]], rotations[ii[keep]], f,
                               sigma_mm=0.003, iterations=10)
    np.testing.assert_allclose(per_obs.xyz, bulk.xyz, atol=1e-9)
    for j in rng.choice(300, 15, replace=False):
        sel = keep & (pi == j)
        single = space_intersection(xy_noisy[sel], positions[ii[sel]], rotations[ii[sel]], f, sigma_mm=0.003)
        np.testing.assert_allclose(bulk.xyz[j], single.xyz, atol=1e-7)
        np.testing.assert_allclose(bulk.covariance[j], single.cofactor, rtol=1e-6)
        assert bulk.n_rays[j] == sel.sum()
        np.testing.assert_allclose(bulk.rms_residual_mm[j], np.sqrt(np.mean(single.residuals_mm ** 2)), rtol=1e-6)
    assert np.max(np.abs(bulk.xyz - truth)) < 1.0


def test_bulk_linear_only_noise_free(four_images, rng):
    positions, rotations, f = four_images
    truth = ground_points(rng, 100)
    pi, ii, xy = observe(truth, positions, rotations, f)
    res = intersect_points(pi, xy, positions, rotations, f, image_index=ii, iterations=0)
    assert res.ok.all() and res.iterations == 0
    np.testing.assert_allclose(res.xyz, truth, atol=1e-6)


def test_bulk_status_instead_of_raising(four_images, rng):
    positions, rotations, f = four_images
    truth = ground_points(rng, 4)
    pi, ii, xy = observe(truth, positions, rotations, f)
    # point 1: seen once; point 2: seen twice in the same image (parallel rays);
    # point 3: rays turned away from each other (they meet behind the cameras); point 4: no rays at all
    sel = (pi == 0) | ((pi == 1) & (ii == 0))
    pi_b, ii_b, xy_b = pi[sel], ii[sel], xy[sel]
    x2 = project_to_focal_plane(truth[2], positions[0], rotations[0], f).xy_mm
    pi_b = np.r_[pi_b, 2, 2]
    ii_b = np.r_[ii_b, 0, 0]
    xy_b = np.r_[xy_b, [x2, x2]]
    # diverging pair for point 3: image 0 looks left, image 1 looks right
    pi_b = np.r_[pi_b, 3, 3]
    ii_b = np.r_[ii_b, 0, 1]
    xy_b = np.r_[xy_b, [[-40.0, 0.0], [40.0, 0.0]]]
    res = intersect_points(pi_b, xy_b, positions, rotations, f, image_index=ii_b, n_points=5)
    np.testing.assert_array_equal(res.status, [STATUS_OK, STATUS_TOO_FEW_RAYS, STATUS_PARALLEL_RAYS,
                                               STATUS_BEHIND_CAMERA, STATUS_TOO_FEW_RAYS])
    np.testing.assert_array_equal(res.n_rays, [4, 1, 2, 2, 0])
    np.testing.assert_allclose(res.xyz[0], truth[0], atol=1e-6)
    assert np.all(np.isnan(res.xyz[1:]))
    assert np.all(np.isnan(res.covariance[1:]))


def test_fewer_than_two_rays_raises(four_images):
    positions, rotations, f = four_images
    with pytest.raises(DegenerateGeometryError, match="at least 2 rays"):
        space_intersection([[1.0, 2.0]], positions[:1], rotations[:1], f)


def test_parallel_rays_raise(four_images):
    positions, rotations, f = four_images
    x = np.array([300.0, 300.0, 0.0])
    # the second camera sits on the first camera's ray to the point: identical directions
    c2 = positions[0] + 0.5 * (x - positions[0])
    pos = np.array([positions[0], c2])
    rot = np.array([rotations[0], rotations[0]])
    xy = project_to_focal_plane(x, pos, rot, f).xy_mm
    with pytest.raises(DegenerateGeometryError, match="parallel"):
        space_intersection(xy, pos, rot, f)
    # the same image point measured twice in one image
    xy1 = project_to_focal_plane(x, positions[0], rotations[0], f).xy_mm
    with pytest.raises(DegenerateGeometryError, match="parallel"):
        space_intersection([xy1, xy1], positions[[0, 0]], rotations[[0, 0]], f)


def test_nearly_parallel_threshold(four_images):
    positions, rotations, f = four_images
    x = np.array([300.0, 300.0, 0.0])
    direction = (positions[0] - x) / np.linalg.norm(positions[0] - x)
    dist = np.linalg.norm(positions[0] - x)
    side = np.cross(direction, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    for angle, raises in [(5e-7, True), (1e-4, False)]:
        c2 = x + dist * (np.cos(angle) * direction + np.sin(angle) * side)
        pos = np.array([positions[0], c2])
        rot = np.array([rotations[0], rotations[0]])
        xy = project_to_focal_plane(x, pos, rot, f).xy_mm
        if raises:
            with pytest.raises(DegenerateGeometryError, match="parallel"):
                space_intersection(xy, pos, rot, f)
        else:
            res = space_intersection(xy, pos, rot, f)
            np.testing.assert_allclose(res.max_intersection_angle_rad, angle, rtol=1e-3)
            np.testing.assert_allclose(res.xyz, x, atol=1e-3)


def test_rays_meeting_behind_raise(four_images):
    positions, rotations, f = four_images
    with pytest.raises(DegenerateGeometryError, match="behind"):
        space_intersection([[-40.0, 0.0], [40.0, 0.0]], positions[:2], rotations[:2], f)


def test_input_validation(four_images):
    positions, rotations, f = four_images
    xy = np.zeros((2, 2))
    with pytest.raises(InputError, match="sigma_mm"):
        space_intersection(xy, positions[:2], rotations[:2], f, sigma_mm=-1.0)
    with pytest.raises(InputError, match="sigma_mm"):
        space_intersection(xy, positions[:2], rotations[:2], f, sigma_mm=np.ones(5))
    with pytest.raises(InputError, match="positions"):
        space_intersection(xy, positions[:3], rotations[:2], f)
    with pytest.raises(InputError, match="point_index"):
        intersect_points([0, 1.5], xy, positions[:2], rotations[:2], f)
    with pytest.raises(InputError, match="image_index"):
        intersect_points([0, 0], xy, positions[:2], rotations[:2], f, image_index=[0, 7])


def test_weights_per_coordinate(four_images, rng):
    """A much worse y-coordinate in one image barely moves the weighted solution."""
    positions, rotations, f = four_images
    x = np.array([300.0, 300.0, 10.0])
    xy = project_to_focal_plane(x, positions, rotations, f).xy_mm
    xy[0, 1] += 0.5
    sigma = np.full((4, 2), 0.003)
    sigma[0, 1] = 1000.0
    res = space_intersection(xy, positions, rotations, f, sigma_mm=sigma)
    np.testing.assert_allclose(res.xyz, x, atol=1e-3)


def _reference_intersection(point_index, xy, positions, rotations, f, sigma, n_points, iterations, tolerance=1e-10,
                            min_angle_rad=1e-6):
    """Straightforward per-point form of intersect_points: a loop over the points with numpy's
    eigvalsh, solve and inv, every point taking the same number of Gauss-Newton steps."""
    origin = positions.mean(axis=0)
    w = np.broadcast_to(1.0 / sigma ** 2, xy.shape)
    status = np.zeros(n_points, dtype=int)
    xyz = np.full((n_points, 3), np.nan)
    cov = np.full((n_points, 3, 3), np.nan)
    rms = np.full(n_points, np.nan)
    steps = np.full((n_points, iterations), np.nan)
    states = []
    for j in range(n_points):
        sel = np.flatnonzero(point_index == j)
        if len(sel) < 2:
            status[j] = STATUS_TOO_FEW_RAYS
            states.append(None)
            continue
        c, m = positions[sel] - origin, rotations[sel]
        d = np.array([mk.T @ np.r_[x, -f] for mk, x in zip(m, xy[sel])])
        d /= np.linalg.norm(d, axis=1)[:, None]
        n = sum(np.eye(3) - np.outer(dk, dk) for dk in d)
        if np.linalg.eigvalsh(n)[0] < 1.0 - np.cos(min_angle_rad):
            status[j] = STATUS_PARALLEL_RAYS
            states.append(None)
            continue
        x = np.linalg.solve(n, sum((np.eye(3) - np.outer(dk, dk)) @ ck for dk, ck in zip(d, c)))
        states.append([sel, c, m, x, None])

    def linearize(state):
        sel, c, m, x, _ = state
        uvw = np.einsum("kij,kj->ki", m, x - c)
        if np.any(uvw[:, 2] >= 0.0):
            return None
        computed = -f * uvw[:, :2] / uvw[:, 2:3]
        a = collinearity_jacobian_point(x, c, m, f)
        b = xy[sel] - computed
        normal = sum(ak.T @ np.diag(wk) @ ak for ak, wk in zip(a, w[sel]))
        rhs = sum(ak.T @ (wk * bk) for ak, wk, bk in zip(a, w[sel], b))
        return normal, rhs, -b, np.mean(np.linalg.norm(uvw, axis=1))

    for j, state in enumerate(states):
        if state is None:
            continue
        lin = linearize(state)
        for k in range(iterations + 1):
            if lin is None:
                status[j] = STATUS_BEHIND_CAMERA
                break
            if state[4] is None:
                state[4] = tolerance * (1.0 + lin[3])  # from the linear start
            if k == iterations:
                break
            step = np.linalg.solve(lin[0], lin[1])
            steps[j, k] = np.linalg.norm(step)
            state[3] = state[3] + step
            lin = linearize(state)
        if status[j] == STATUS_OK:
            if iterations > 0 and steps[j, -1] > state[4]:
                status[j] = STATUS_NOT_CONVERGED
            xyz[j] = state[3] + origin
            cov[j] = np.linalg.inv(lin[0])
            rms[j] = np.sqrt(np.mean(lin[2] ** 2))
    return xyz, status, cov, rms


@pytest.mark.parametrize("compiled", [True, False])
def test_bulk_matches_per_point_reference(rng, monkeypatch, compiled):
    """intersect_points against the per-point reference on a random block of 8 oblique images with
    2 to 8 rays per point, points seen once or never, parallel rays (one image point measured twice)
    and rays meeting behind the cameras, sigmas per observation and coordinate: the same status codes, points to 1e-9 m, covariances and
    RMS residuals to 1e-9 relative, with the compiled linearisation and with the numpy path."""
    if not compiled:
        monkeypatch.setenv("PUSHBROOM_NO_CODEGEN", "1")
    n_images, n_good, f, sigma = 8, 300, 100.0, 0.003
    positions = np.c_[rng.uniform(0, 600, (n_images, 2)), rng.uniform(900, 1100, n_images)] + [512000.0, 5.4e6, 0.0]
    rotations = rotation_matrix(*np.radians(rng.uniform(-8, 8, (3, n_images))))
    truth = np.c_[rng.uniform(150, 450, (n_good, 2)), rng.uniform(-30, 60, n_good)] + [512000.0, 5.4e6, 0.0]
    pi, ii = np.repeat(np.arange(n_good), n_images), np.tile(np.arange(n_images), n_good)
    keep = rng.uniform(size=pi.size) < rng.uniform(0.2, 1.0, n_good)[pi]
    keep[::n_images] = keep[1::n_images] = True  # at least two rays each
    pi, ii = pi[keep], ii[keep]
    xy = project_to_focal_plane(truth[pi], positions[ii], rotations[ii], f).xy_mm + rng.normal(0, sigma, (pi.size, 2))
    # point n_good: one ray; n_good + 1: the same image point twice (parallel); n_good + 2: diverging
    # rays meeting behind the cameras; n_good + 3: no ray
    extra_pi = np.array([n_good, n_good + 1, n_good + 1, n_good + 2, n_good + 2])
    extra_ii = np.array([0, 1, 1, 0, 1])
    extra_xy = np.r_[xy[:1], xy[2:3], xy[2:3], [[-60.0, 0.0], [60.0, 0.0]]]
    order = rng.permutation(pi.size + extra_pi.size)  # points' observations interleaved
    pi, ii, xy = np.r_[pi, extra_pi][order], np.r_[ii, extra_ii][order], np.r_[xy, extra_xy][order]
    n_points = n_good + 4
    sigma = rng.uniform(0.5, 2.0, (pi.size, 2)) * sigma  # per observation and coordinate
    for iterations in (0, 1, 10):
        bulk = intersect_points(pi, xy, positions, rotations, f, sigma_mm=sigma, n_points=n_points,
                                image_index=ii, iterations=iterations)
        xyz, status, cov, rms = _reference_intersection(pi, xy, positions[ii], rotations[ii], f, sigma, n_points,
                                                        bulk.iterations)
        if iterations < 10:
            assert bulk.iterations == iterations
        else:  # converged before the limit
            assert 1 < bulk.iterations < 10
        np.testing.assert_array_equal(bulk.status, status)
        assert set(status) == ({STATUS_OK, STATUS_TOO_FEW_RAYS, STATUS_PARALLEL_RAYS, STATUS_BEHIND_CAMERA}
                               if iterations != 1 else
                               {STATUS_NOT_CONVERGED, STATUS_TOO_FEW_RAYS, STATUS_PARALLEL_RAYS, STATUS_BEHIND_CAMERA})
        np.testing.assert_allclose(bulk.xyz, xyz, rtol=0, atol=1e-9)
        np.testing.assert_allclose(bulk.covariance, cov, rtol=1e-9, atol=0)
        np.testing.assert_allclose(bulk.rms_residual_mm, rms, rtol=1e-9, atol=0)
        np.testing.assert_array_equal(bulk.n_rays, np.bincount(pi, minlength=n_points))
        if iterations == 10:
            assert np.max(np.abs(bulk.xyz[:n_good] - truth)) < 1.0


def test_closed_form_3x3_against_numpy(rng):
    """The closed-form smallest eigenvalue and solve of symmetric 3 x 3 matrices against
    np.linalg.eigvalsh / solve: random SPD matrices, the sums of I - d d^T of two exactly
    parallel rays (eigenvalues 0, 2, 2), multiples of I (a triple eigenvalue) and matrices with
    a double smallest eigenvalue."""
    from frame.intersection import (
        UPPER,
        _smallest_eigenvalue_3x3,
        _solve_symmetric_3x3,
    )

    g = rng.normal(size=(200, 3, 3))
    spd = g @ np.swapaxes(g, 1, 2) + 1e-3 * np.eye(3)
    d = rng.normal(size=(50, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    parallel = 2.0 * (np.eye(3) - d[:, :, None] * d[:, None, :])
    q, _ = np.linalg.qr(rng.normal(size=(50, 3, 3)))
    double = q @ (np.array([1.0, 1.0, 5.0])[None, :, None] * np.swapaxes(q, 1, 2))
    a = np.concatenate([spd, parallel, 3.0 * np.eye(3)[None].repeat(5, 0), double])
    upper = np.stack([a[:, i, j] for i, j in UPPER])
    eig = np.linalg.eigvalsh(a)
    error = np.abs(_smallest_eigenvalue_3x3(upper) - eig[:, 0]) / eig[:, 2]
    simple = np.r_[np.ones(len(spd) + len(parallel), bool), np.zeros(5 + len(double), bool)]
    assert np.all(error[simple] < 1e-14)  # eps-accurate: the parallel-ray threshold is 5e-13
    assert np.all(error[~simple] < 1e-7)  # repeated smallest eigenvalue: sqrt(eps) accuracy
    assert np.all(np.abs(_smallest_eigenvalue_3x3(upper[:, len(spd):len(spd) + len(parallel)])) < 1e-14)
    regular = eig[:, 0] > 1e-6 * eig[:, 2]
    r = rng.normal(size=(3, a.shape[0]))
    x, det = _solve_symmetric_3x3(upper[:, regular], r[:, regular])
    np.testing.assert_allclose(x.T, np.linalg.solve(a[regular], r.T[regular][:, :, None])[:, :, 0], rtol=1e-9)
    np.testing.assert_allclose(det, np.linalg.det(a[regular]), rtol=1e-9)


def test_the_compiled_linearisation_equals_the_symbolic_equations(rng):
    """The hand-written C of the intersection (kept for speed) against the sums generated from the
    symbolic collinearity and ray equations, on random observations with some behind the cameras."""
    from frame import intersection_kernel as ik

    if ik._kernel("linearize") is None:
        pytest.skip("no C compiler (or PUSHBROOM_NO_CODEGEN set): only the generated form exists")
    n, n_points = 4000, 300
    pi = rng.integers(0, n_points, n)
    rotations = rotation_matrix(*rng.normal(0, 0.1, (3, n)))
    m = np.ascontiguousarray(rotations.reshape(n, 9).T)
    c = np.ascontiguousarray(np.c_[rng.normal(0, 200, (n, 2)), rng.uniform(900, 1100, n)].T)
    f = rng.uniform(80, 120, n)
    xr = rng.normal(0, 20, (2, n))
    compiled, generated = ik.linear_sums(pi, n_points, m, c, xr, f), ik.linear_sums_generated(pi, n_points, m, c, xr, f)
    for a, b in zip(compiled, generated):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13 * np.abs(b).max())
    xyz = np.ascontiguousarray(np.c_[rng.normal(0, 200, (n_points, 2)), rng.normal(0, 30, n_points)].T)
    xyz[2, :5] = 2000.0  # above the cameras: their observations are behind (W >= 0)
    w = rng.uniform(0.5, 2.0, (2, n))
    xy, pp = rng.normal(0, 20, (2, n)), rng.normal(0, 0.1, (2, n))
    compiled, generated = ik.linearize(pi, xyz, m, c, f, w, xy, pp), ik.linearize_generated(pi, xyz, m, c, f, w, xy, pp)
    behind = compiled[0]
    assert behind.any() and not behind.all()
    np.testing.assert_array_equal(behind, generated[0])
    for a, b in zip(compiled[1:4], generated[1:4]):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())
    np.testing.assert_allclose(compiled[4][:, ~behind], generated[4][:, ~behind], rtol=1e-12, atol=1e-12)
