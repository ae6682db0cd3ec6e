"""Variance component estimation: one variance factor per observation group (Foerstner 1979).

The a priori covariance of group k is sigma_k^2 C_k with C_k given (the sigmas of the project)
and sigma_k^2 unknown.  Foerstner's iterative estimate, which converges to Helmert's (and to
the restricted maximum-likelihood estimate), is

    s_k^2 = Omega_k / r_k,        Omega_k = v_k^T P_k v_k,   r_k = sum_{i in k} r_i,

with the residuals and redundancy numbers of the adjustment at the current weights
(:class:`frame.adjustment.statistics.GroupStatistics`: ``variance_component``).  Each iteration
scales the variances of every group by its estimate (C_k <- s_k^2 C_k: sigmas by s_k, covariance
blocks by s_k^2), adjusts again, and estimates again, until every s_k^2 is within ``tolerance``
of 1; the product of the factors applied is the estimated variance factor of the group.  A group
with little redundancy (r_k below ``MIN_GROUP_REDUNDANCY``) is not estimated and keeps its
given variances: the estimate's relative standard deviation is about sqrt(2 / r_k), and such a
group drifts (a smaller variance lowers its r_k, which lowers the estimate again); a group
whose r_k falls below it during the iteration keeps the factor it has reached.

The scaling works on the problem's groups in place (``ResidualGroup.sigma``, or
``set_covariance`` for covariance blocks), multiplicatively, so that components which refresh
their sigmas at the adjusted values keep the factors (they rescale what they find).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError

__all__ = ["VarianceComponentEstimate", "estimate_variance_components", "scale_observation_group",
           "VCE_TOLERANCE", "VCE_MAX_ITERATIONS", "MIN_GROUP_REDUNDANCY"]

#: Converged when every estimated variance factor of an iteration is within this of 1.
VCE_TOLERANCE = 1e-3
#: Upper bound on the adjustments of the iteration.
VCE_MAX_ITERATIONS = 30
#: Groups with less redundancy than this are not estimated (sqrt(2 / 5): 63 % uncertainty of the variance).
MIN_GROUP_REDUNDANCY = 5.0


@dataclass
class VarianceComponentEstimate:
    """The outcome of :func:`estimate_variance_components`.

    Attributes
    ----------
    labels : list of str
        The observation groups.
    factors : ndarray (n_groups,)
        Estimated variance factor of each group: sigma_k^2 (its sigmas came out sqrt(factor)
        times the given ones); 1 for groups that were not estimated.
    estimated : ndarray of bool (n_groups,)
        False for groups with too little redundancy (``MIN_GROUP_REDUNDANCY``) to be estimated.
    iterations : int
        Adjustments made after the first.
    converged : bool
    history : list of ndarray
        The factors of every iteration (the estimate s_k^2 of each step).
    """

    labels: list
    factors: np.ndarray
    estimated: np.ndarray
    iterations: int
    converged: bool
    history: list = field(default_factory=list)

    @property
    def sigma_factors(self) -> np.ndarray:
        """sqrt(factors)."""
        return np.sqrt(self.factors)

    def as_dict(self) -> dict:
        """{label: factor}."""
        return {label: float(f) for label, f in zip(self.labels, self.factors)}


def scale_observation_group(problem, group_name: str, rows: np.ndarray, components, factor: float) -> None:
    """Multiply the a priori variances of one observation group by ``factor`` (sigmas by its root)."""
    group = problem.group(group_name)
    components = np.asarray(components, dtype=np.int64)
    if group.noise is None:
        group.sigma[rows[:, None], components[None, :]] *= np.sqrt(factor)
        return
    covariance = group.noise.covariance.copy()
    cells = (rows[:, None, None], components[None, :, None], components[None, None, :])
    covariance[cells] *= factor
    group.set_covariance(covariance)


def estimate_variance_components(adjust, max_iterations: int = VCE_MAX_ITERATIONS,
                                 tolerance: float = VCE_TOLERANCE):
    """Foerstner's iterative variance component estimation (module docstring).

    Parameters
    ----------
    adjust : callable
        ``adjust(first) -> (problem, statistics, state)``: adjusts the problem at its current
        weights (``first``: the adjustment that was already made may be returned as it is) and
        returns the problem, its :class:`~frame.adjustment.statistics.AdjustmentStatistics`
        (with cofactors) and whatever the caller needs of the last adjustment.
    max_iterations, tolerance : see the module constants.

    Returns
    -------
    (VarianceComponentEstimate, statistics, state)
        Of the last adjustment (at the estimated weights).
    """
    if not (isinstance(max_iterations, (int, np.integer)) and max_iterations >= 1):
        raise InputError(f"variance components: expected max_iterations >= 1, found {max_iterations!r}")
    problem, stats, state = adjust(True)
    if stats.tests is None:
        raise InputError("variance components need the redundancy numbers: compute the cofactors")
    labels = [g.label for g in stats.groups]
    cumulative = np.ones(len(labels))
    estimated = np.array([g.redundancy >= MIN_GROUP_REDUNDANCY for g in stats.groups])
    history = []
    converged = False
    iterations = 0
    while True:
        estimated &= np.array([g.redundancy >= MIN_GROUP_REDUNDANCY for g in stats.groups])
        step = np.array([g.variance_component if e else 1.0 for g, e in zip(stats.groups, estimated)])
        bad = estimated & ~(step > 0)
        if bad.any():
            names = [labels[i] for i in np.flatnonzero(bad)]
            raise InputError(f"variance components: the residuals of {names} vanish; their variance cannot be estimated")
        history.append(step)
        if np.all(np.abs(step - 1.0) <= tolerance):
            converged = True
            break
        if iterations >= max_iterations:
            break
        for g, factor in zip(stats.groups, step):
            if factor != 1.0:
                scale_observation_group(problem, g.residual_group, g.rows, g.components, float(factor))
        cumulative *= step
        iterations += 1
        problem, stats, state = adjust(False)
    for g, factor in zip(stats.groups, cumulative):
        g.variance_factor = float(factor)
    estimate = VarianceComponentEstimate(labels, cumulative, estimated, iterations, converged, history)
    stats.variance_components = estimate
    return estimate, stats, state
