"""Ground coordinates of points seen in several RPC images: least-squares intersection of their rays.

Vectorised over points: Gauss-Newton in (lon, lat, h) with the unknowns scaled to metres (east,
north, up) on WGS 84 (:func:`metres_per_degree`), started from each point's first observation
localised at its RPC's height offset.
"""

from __future__ import annotations

import numpy as np

__all__ = ["intersect", "metres_per_degree"]

_A = 6378137.0
_E2 = 6.69437999014e-3  # WGS 84 first eccentricity squared


def metres_per_degree(lat_deg, h_m):
    """(east, north) metres per degree of longitude and latitude on WGS 84 at (lat, h).

    east = (N + h) cos(lat) pi/180, north = (M + h) pi/180 with the prime-vertical radius
    N = a / sqrt(1 - e^2 sin^2 lat) and the meridian radius M = a (1 - e^2) / (1 - e^2 sin^2 lat)^1.5.
    """
    lat = np.radians(lat_deg)
    w = 1.0 - _E2 * np.sin(lat) ** 2
    prime = _A / np.sqrt(w)
    meridian = _A * (1.0 - _E2) / (w * np.sqrt(w))
    return (prime + h_m) * np.cos(lat) * np.pi / 180.0, (meridian + h_m) * np.pi / 180.0


def intersect(rpcs, point_index, image_index, col, row, n_points, start=None, iterations=10):
    """Least-squares intersection of RPC rays, vectorised over points (Gauss-Newton in lon, lat, h).

    Minimises sum |project_i(X_p) - (col, row)_i|^2 per point p over its observations i.  The
    start is the localisation of each point's first observation at its RPC's height offset.
    Returns (n_points, 3) lon, lat, h; points seen once keep their start, points whose start
    cannot be localised are NaN.
    """
    rpcs = list(rpcs)
    if start is None:
        start = np.full((n_points, 3), np.nan)
        first = np.unique(point_index, return_index=True)[1]
        for k, rpc in enumerate(rpcs):
            sel = first[image_index[first] == k]
            if len(sel):
                h = np.full(len(sel), rpc.height_off)
                lon, lat, _ = rpc.localize(col[sel], row[sel], h)
                start[point_index[sel]] = np.stack([lon, lat, h], 1)
    x = np.array(start, dtype=float)
    for _ in range(iterations):
        normal = np.zeros((n_points, 3, 3))
        rhs = np.zeros((n_points, 3))
        for k, rpc in enumerate(rpcs):
            sel = np.flatnonzero(image_index == k)
            # Points whose start could not be localised stay NaN (the caller decides) instead of
            # failing the whole batch.
            sel = sel[np.all(np.isfinite(x[point_index[sel]]), axis=1)]
            if len(sel) == 0:
                continue
            p = x[point_index[sel]]
            c, r = rpc.project(p[:, 0], p[:, 1], p[:, 2])
            jac = rpc.project_jacobian(p[:, 0], p[:, 1], p[:, 2])
            # Unknowns in metres (east, north, up) for a well-scaled 3x3 system.
            east, north = metres_per_degree(p[:, 1], p[:, 2])
            jac = jac / np.stack([east, north, np.ones_like(east)], 1)[:, None, :]
            v = np.stack([col[sel] - c, row[sel] - r], 1)
            np.add.at(normal, point_index[sel], np.einsum("nki,nkj->nij", jac, jac))
            np.add.at(rhs, point_index[sel], np.einsum("nki,nk->ni", jac, v))
        ok = np.abs(np.linalg.det(normal)) > 1e-12 * np.maximum(np.einsum("pii->p", normal), 1e-300) ** 3
        step = np.zeros_like(rhs)
        step[ok] = np.linalg.solve(normal[ok], rhs[ok][..., None])[..., 0]
        east, north = metres_per_degree(x[:, 1], x[:, 2])
        x = x + np.stack([step[:, 0] / east, step[:, 1] / north, step[:, 2]], 1)
    return x
