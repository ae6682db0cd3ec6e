"""Interpolation of tabulated samples: the one Lagrange implementation, and resampling.

Lagrange: the polynomial of degree ``degree`` through the ``degree + 1`` samples of a window
around t,

    p(t) = sum_j w_j(t) y_{s+j},     w_j(t) = prod_{k != j} (t - t_{s+k}) / (t_{s+j} - t_{s+k}),

with the window centred on the sample interval [t_i, t_{i+1}] of t (``s = i - floor((degree - 1) / 2)``:
for an even degree one sample more on the right).
Near the ends of the table the window either shifts inward (``ends="shift"``: always
``degree + 1`` samples, the window of the GNSS/IMU strips) or shrinks symmetrically
(``ends="shrink"``: degree 7, 5, 3, 1 windows, the convention of CSM line-scan models, for an odd
``degree``).  Times outside the table extrapolate with the first or last window.

Resampling, for tables that arrive on irregular grids: cubic Hermite interpolation of positions
with their velocities (:func:`hermite_resample`) and spherical linear interpolation of
quaternions (:func:`slerp_resample`).  Quaternions are interpolated component-wise after
:func:`align_quaternion_signs` and normalised (:func:`interpolate_quaternions`).
"""

from __future__ import annotations

import numpy as np

from frame.errors import InputError

__all__ = ["lagrange_window", "window_denominators", "lagrange_weights_uniform", "lagrange_interpolate",
           "align_quaternion_signs", "interpolate_quaternions", "hermite_resample", "slerp_resample",
           "uniform_times"]

ENDS = ("shift", "shrink")


def window_denominators(sample_times: np.ndarray, degree: int) -> np.ndarray:
    """1 / prod_{k != j} (t_{s+j} - t_{s+k}) for every window start s: shape (n - degree, degree + 1)."""
    sample_times = np.asarray(sample_times, dtype=float)
    n = len(sample_times)
    nodes = sample_times[np.arange(n - degree)[:, None] + np.arange(degree + 1)]
    out = np.ones(nodes.shape)
    for j in range(degree + 1):
        for k in range(degree + 1):
            if k != j:
                out[:, j] *= nodes[:, j] - nodes[:, k]
    return 1.0 / out


def _weights(sample_times, t, start, n_samples, inverse=None):
    """Lagrange weights (n, n_samples) of windows of ``n_samples`` samples (degree n_samples - 1) from
    ``start`` (prefix/suffix products)."""
    diff = [t - np.take(sample_times, start + k) for k in range(n_samples)]  # t - t_k
    prefix = [np.ones_like(t)]
    for k in range(n_samples - 1):
        prefix.append(prefix[-1] * diff[k])
    suffix = [np.ones_like(t)]
    for k in range(n_samples - 1, 0, -1):
        suffix.append(suffix[-1] * diff[k])
    suffix = suffix[::-1]
    if inverse is None:
        inverse = np.ones((len(t), n_samples))
        for j in range(n_samples):
            for k in range(n_samples):
                if k != j:
                    inverse[:, j] /= np.take(sample_times, start + j) - np.take(sample_times, start + k)
    return np.stack([prefix[j] * suffix[j] * inverse[..., j] for j in range(n_samples)], axis=-1)


def lagrange_window(sample_times, t, degree: int, inverse_denominators=None, ends: str = "shift"):
    """Window start (n,) and Lagrange weights (n, degree + 1) at times t (n,).

    ``inverse_denominators`` (:func:`window_denominators`, ``ends="shift"`` only) saves their
    computation when the same table is evaluated often.  With ``ends="shrink"`` the windows near
    the ends have fewer samples; their weights are padded with zeros (and their window indices stay
    inside the table), so ``sum_j w_j y[start + j]`` holds for every row.
    """
    sample_times = np.asarray(sample_times, dtype=float)
    t = np.asarray(t, dtype=float)
    n = len(sample_times)
    if n < 2 or degree < 1 or degree > n - 1:
        raise InputError(f"lagrange_window: degree {degree} needs between 2 and {n} samples, found {n}")
    if ends not in ENDS:
        raise InputError(f"lagrange_window: ends must be one of {ENDS}, found {ends!r}")
    interval = np.clip(np.searchsorted(sample_times, t, side="right") - 1, 0, n - 2)
    if ends == "shift":
        start = np.clip(interval - (degree - 1) // 2, 0, n - degree - 1)
        inverse = None if inverse_denominators is None else inverse_denominators[start]
        return start, _weights(sample_times, t, start, degree + 1, inverse)
    if degree % 2 == 0:
        raise InputError(f"lagrange_window: ends='shrink' needs an odd degree (an even number of samples), "
                         f"found {degree}")
    half = (degree + 1) // 2
    # samples available on each side of the interval: interval + 1 on the left, n - 1 - interval on the right
    side = np.minimum(half, np.minimum(interval + 1, n - 1 - interval))
    start = interval - side + 1
    weights = np.zeros(t.shape + (degree + 1,))
    for s in np.unique(side):
        sel = side == s
        weights[sel, : 2 * s] = _weights(sample_times, t[sel], start[sel], 2 * s)
    # padded entries read the last sample of the table (weight 0)
    start = np.minimum(start, n - degree - 1)
    offset = (interval - side + 1) - start
    if np.any(offset):
        shifted = np.zeros_like(weights)
        for o in np.unique(offset):
            sel = offset == o
            shifted[sel, o:] = weights[sel, : degree + 1 - o]
        weights = shifted
    return start, weights


def lagrange_interpolate(sample_times, values, t, degree: int, ends: str = "shift"):
    """sum_j w_j(t) y_{s+j} of samples ``values`` (n, k) at times t (m,): shape (m, k)."""
    values = np.asarray(values, dtype=float)
    start, weights = lagrange_window(sample_times, np.atleast_1d(t), degree, ends=ends)
    window = start[:, None] + np.arange(weights.shape[1])
    return np.einsum("mj,mjk->mk", weights, values[window])


def lagrange_weights_uniform(u: np.ndarray, degree: int) -> np.ndarray:
    """Lagrange weights (n, degree + 1) at local coordinates u of equally spaced nodes 0, 1, ..., degree."""
    u = np.asarray(u, dtype=float)
    weights = np.ones(u.shape + (degree + 1,))
    for j in range(degree + 1):
        for k in range(degree + 1):
            if k != j:
                weights[..., j] *= (u - k) / (j - k)
    return weights


def align_quaternion_signs(q):
    """Flip quaternions (n, 4) so that consecutive ones have a non-negative dot product.

    q and -q are the same rotation; tables may switch sign between samples, and an interpolation
    across such a switch would pass near the zero quaternion.  Each sample's sign is chosen
    relative to the previous (already aligned) one.
    """
    q = np.array(q, dtype=float)
    dots = np.sum(q[1:] * q[:-1], axis=1)
    flips = np.concatenate([[1.0], np.cumprod(np.where(dots < 0, -1.0, 1.0))])
    return q * flips[:, None]


def interpolate_quaternions(sample_times, quaternions, t, degree: int, ends: str = "shift"):
    """Component-wise Lagrange of sign-aligned quaternions (n, 4), normalised: shape (m, 4).

    Any component order works (scalar first or last) since every component is treated alike.
    """
    q = lagrange_interpolate(sample_times, quaternions, t, degree, ends)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def uniform_times(first_s: float, last_s: float, count: int) -> np.ndarray:
    """``count`` equally spaced times from ``first_s`` to ``last_s`` (both included)."""
    return first_s + np.arange(count) * ((last_s - first_s) / (count - 1))


def hermite_resample(sample_times, positions, velocities, t):
    """Cubic Hermite interpolation of positions (n, 3) with velocities (n, 3) at times t (m,).

    On the sample interval [t_k, t_{k+1}] of t, with h = t_{k+1} - t_k and u = (t - t_k) / h:

        p(t) = (2u^3 - 3u^2 + 1) p_k + (u^3 - 2u^2 + u) h v_k + (-2u^3 + 3u^2) p_{k+1} + (u^3 - u^2) h v_{k+1}

    Returns positions (m, 3) and velocities (m, 3) (the derivative of p).
    """
    sample_times = np.asarray(sample_times, dtype=float)
    p = np.asarray(positions, dtype=float)
    v = np.asarray(velocities, dtype=float)
    t = np.atleast_1d(np.asarray(t, dtype=float))
    k = np.clip(np.searchsorted(sample_times, t, side="right") - 1, 0, len(sample_times) - 2)
    h = (sample_times[k + 1] - sample_times[k])[:, None]
    u = ((t - sample_times[k]) / h[:, 0])[:, None]
    u2, u3 = u * u, u * u * u
    position = ((2 * u3 - 3 * u2 + 1) * p[k] + (u3 - 2 * u2 + u) * h * v[k] + (-2 * u3 + 3 * u2) * p[k + 1]
                + (u3 - u2) * h * v[k + 1])
    velocity = ((6 * u2 - 6 * u) * p[k] / h + (3 * u2 - 4 * u + 1) * v[k] + (-6 * u2 + 6 * u) * p[k + 1] / h
                + (3 * u2 - 2 * u) * v[k + 1])
    return position, velocity


def slerp_resample(sample_times, quaternions, t):
    """Spherical linear interpolation of unit quaternions (n, 4) at times t (m,): shape (m, 4).

    On the interval [t_k, t_{k+1}] with u = (t - t_k) / (t_{k+1} - t_k) and the angle theta between
    q_k and the sign-aligned q_{k+1}: q = (sin((1 - u) theta) q_k + sin(u theta) q_{k+1}) / sin(theta)
    (linear, then normalised, where theta vanishes).
    """
    sample_times = np.asarray(sample_times, dtype=float)
    q = align_quaternion_signs(np.asarray(quaternions, dtype=float))
    t = np.atleast_1d(np.asarray(t, dtype=float))
    k = np.clip(np.searchsorted(sample_times, t, side="right") - 1, 0, len(sample_times) - 2)
    u = ((t - sample_times[k]) / (sample_times[k + 1] - sample_times[k]))[:, None]
    a, b = q[k], q[k + 1]
    cos_theta = np.clip(np.sum(a * b, axis=1, keepdims=True), -1.0, 1.0)
    theta = np.arccos(cos_theta)
    small = theta < 1e-12
    sin_theta = np.where(small, 1.0, np.sin(theta))
    wa = np.where(small, 1.0 - u, np.sin((1.0 - u) * theta) / sin_theta)
    wb = np.where(small, u, np.sin(u * theta) / sin_theta)
    out = wa * a + wb * b
    return out / np.linalg.norm(out, axis=1, keepdims=True)
