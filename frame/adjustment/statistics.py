"""The statistics of an adjustment, computed once in the core for every model.

A model declares its parameter sets and residual groups, and the parts of its groups that are
judged apart (:class:`frame.adjustment.problem.ObservationGroup`: the image points of one camera,
GNSS positions, IMU attitudes, control points, each constraint group); everything else is here:

- redundancy r = n - u (observed components minus free unknowns) and the weighted sum of
  squares Omega = v^T P v (the final robust weights included);
- sigma0 a posteriori, s0 = sqrt(Omega / r), and its ratio to the a priori sigma0 = 1, with the
  global test: Omega / sigma0^2 follows chi^2(r) when the a priori weights are right;
- per observation group k: the count n_k of observed components, its redundancy
  r_k = sum_{i in k} r_i and share r_k / n_k, the RMS of the normalised residuals v_i / sigma_i,
  its part Omega_k of v^T P v, and its variance component s_k^2 = Omega_k / r_k (Foerstner
  1979: the estimate that :mod:`frame.adjustment.variance_components` iterates);
- per observation: the residual v = f(x) - l, the normalised residual v / sigma, the redundancy
  number, Baarda's w, the minimal detectable blunder and its effects (internal and external
  reliability, :mod:`frame.adjustment.reliability`);
- the posterior cofactor blocks of every parameter set (the marginal Q of each block, from the
  selected inversion of :mod:`frame.adjustment.covariance`); covariances are s0^2 Q.

With correlated components the part of v^T P v of a component is v_i (P v)_i (the parts of one
observation are uncorrelated with each other, so each group's Omega_k is exact).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.stats import chi2

from ..errors import InputError
from .covariance import Cofactors
from .normal_equations import Linearization, NormalEquationStructure
from .problem import Problem
from .reliability import ALPHA0, BETA0, DELTA0, MIN_REDUNDANCY, observation_tests

__all__ = ["GroupStatistics", "AdjustmentStatistics", "adjustment_statistics", "redundancy_of", "sigma0_of",
           "component_contributions"]


def redundancy_of(problem: Problem, datum_defect: int = 0) -> int:
    """r = n - u + d: active observed components minus free unknowns, plus the datum defect d of a free network."""
    rows = sum(int(np.sum(np.isfinite(g.sigma) & g.active[:, None])) for g in problem.residual_groups)
    unknowns = sum(int(p.free.sum()) for p in problem.parameter_sets.values())
    return rows - unknowns + int(datum_defect)


def sigma0_of(weighted_square_sum: float, redundancy: int) -> float:
    """s0 = sqrt(v^T P v / r); nan when r = 0 (nothing to estimate it from)."""
    return float(np.sqrt(weighted_square_sum / redundancy)) if redundancy > 0 else float("nan")


def component_contributions(group, raw: np.ndarray, weights=None) -> np.ndarray:
    """Each component's part of v^T P v (n, m), summing to the group's weighted sum of squares.

    Uncorrelated: p (v_i / sigma_i)^2; correlated: p v_i (P v)_i.  0 for inactive observations and
    components without an observation; p the robust weight (1 without).
    """
    scale = group.active.astype(float)
    if weights is not None:
        scale = scale * weights
    if group.noise is None:
        with np.errstate(invalid="ignore"):
            part = np.where(np.isfinite(group.sigma), (raw / group.sigma) ** 2, 0.0)
    else:
        whitened = np.einsum("nij,nj->ni", group.noise.whitening, raw)
        part = raw * np.einsum("nji,nj->ni", group.noise.whitening, whitened)
        part = np.where(np.isfinite(group.sigma), part, 0.0)
    return part * scale[:, None]


@dataclass
class GroupStatistics:
    """The statistics of one observation group (module docstring).

    Attributes
    ----------
    label : str
    residual_group : str
        The residual group it is a part of.
    rows : ndarray of int
        Its observations in that group.
    components : tuple of int
    count : int
        Observed components (active, with a finite sigma).
    redundancy : float
        r_k = sum r_i (nan without cofactors).
    weighted_square_sum : float
        Omega_k, its part of v^T P v.
    rms_normalized : float
        sqrt(mean (v_i / sigma_i)^2) over its observed components (nan when there are none).
    variance_factor : float
        The factor by which variance component estimation scaled the group's a priori
        variances (1 without it): the estimated variance of unit weight of the group relative
        to the one given.
    """

    label: str
    residual_group: str
    rows: np.ndarray
    components: tuple
    count: int
    redundancy: float
    weighted_square_sum: float
    rms_normalized: float
    variance_factor: float = 1.0

    @property
    def redundancy_share(self) -> float:
        """r_k / n_k (nan without observations or cofactors)."""
        return self.redundancy / self.count if self.count else float("nan")

    @property
    def variance_component(self) -> float:
        """s_k^2 = Omega_k / r_k at the final weights (nan when r_k is about 0)."""
        if not (self.redundancy > MIN_REDUNDANCY * max(self.count, 1)):
            return float("nan")
        return self.weighted_square_sum / self.redundancy

    @property
    def sigma_factor(self) -> float:
        """sqrt(variance_factor): how much larger the group's sigmas came out than given."""
        return float(np.sqrt(self.variance_factor))


@dataclass
class AdjustmentStatistics:
    """Everything the core says about the quality of an adjustment (module docstring).

    Attributes
    ----------
    observations, unknowns, redundancy : int
        Observed components, free unknowns, r = n - u (+ datum defect).
    weighted_square_sum : float
        v^T P v.
    sigma0 : float
        A posteriori sigma0 (nan when r = 0).
    sigma0_apriori : float
        1: the sigmas of the observations are their standard deviations.
    groups : list of GroupStatistics
    residuals, normalized : dict (residual group name) -> ndarray (n, m)
        v = f(x) - l and v / sigma (nan for components without an observation).
    active : dict (residual group name) -> ndarray of bool (n,)
    labels : dict (residual group name) -> the group's labels (ids of the observations)
    tests : dict (residual group name) -> ObservationTests, or None without cofactors
    cofactor_blocks : dict (parameter set name) -> ndarray (n, k, k), or None without cofactors
        Q of every block (tangent coordinates; 0 for fixed ones).
    delta0, alpha0, beta0 : float
        The non-centrality of the minimal detectable blunders and the test's level and power.
    variance_components : object or None
        The estimate of :mod:`frame.adjustment.variance_components` when it ran.
    """

    observations: int
    unknowns: int
    redundancy: int
    weighted_square_sum: float
    sigma0: float
    groups: list
    residuals: dict
    normalized: dict
    active: dict
    labels: dict
    tests: dict | None = None
    cofactor_blocks: dict | None = None
    sigma0_apriori: float = 1.0
    delta0: float = DELTA0
    alpha0: float = ALPHA0
    beta0: float = BETA0
    variance_components: object = None
    parameter_ids: dict = field(default_factory=dict)

    @property
    def sigma0_ratio(self) -> float:
        """s0 / sigma0 a priori."""
        return self.sigma0 / self.sigma0_apriori

    @property
    def covariance_scale(self) -> float:
        """The factor of the cofactors in the covariances: s0^2, or sigma0^2 a priori when r = 0."""
        return self.sigma0**2 if np.isfinite(self.sigma0) else self.sigma0_apriori**2

    def global_test(self, alpha: float = 0.05) -> dict:
        """The chi^2 test of v^T P v / sigma0^2 against r degrees of freedom (two-sided, level alpha).

        Returns ``{"statistic", "redundancy", "lower", "upper", "p_value", "passed"}``; None
        fields when r = 0.
        """
        r = self.redundancy
        t = self.weighted_square_sum / self.sigma0_apriori**2
        if r <= 0:
            return {"statistic": t, "redundancy": r, "lower": None, "upper": None, "p_value": None, "passed": None}
        lower, upper = chi2.ppf(alpha / 2, r), chi2.ppf(1 - alpha / 2, r)
        p = 2.0 * min(chi2.cdf(t, r), chi2.sf(t, r))
        return {"statistic": float(t), "redundancy": int(r), "lower": float(lower), "upper": float(upper),
                "p_value": float(min(p, 1.0)), "passed": bool(lower <= t <= upper)}

    def group(self, label: str) -> GroupStatistics:
        """The observation group called ``label``."""
        for g in self.groups:
            if g.label == label:
                return g
        raise InputError(f"statistics: no observation group {label!r} (groups: {[g.label for g in self.groups]})")

    def covariance(self, set_name: str) -> np.ndarray:
        """Posterior covariance blocks (n, k, k) of a parameter set: covariance_scale Q."""
        if self.cofactor_blocks is None:
            raise InputError("statistics: the adjustment computed no cofactors (covariances were switched off)")
        try:
            return self.covariance_scale * self.cofactor_blocks[set_name]
        except KeyError:
            raise InputError(f"statistics: no parameter set {set_name!r} (sets: {sorted(self.cofactor_blocks)})") from None

    def sigmas(self, set_name: str) -> np.ndarray:
        """Posterior standard deviations (n, k) of a parameter set's tangent coordinates (0 where fixed)."""
        return np.sqrt(np.maximum(np.einsum("nii->ni", self.covariance(set_name)), 0.0))


def adjustment_statistics(structure: NormalEquationStructure, lin: Linearization, q: Cofactors | None = None, *,
                          weights=None, variance_factors=None, datum_defect: int = 0, sigma0_apriori: float = 1.0,
                          delta0: float = DELTA0, tests: bool = True, variance_components=None) -> AdjustmentStatistics:
    """The statistics of a solved problem at its linearization ``lin`` (module docstring).

    Parameters
    ----------
    structure, lin : the normal-equation structure and the linearization at the solution (with
        the final robust weights ``weights``, a list per group or None).
    q : Cofactors or None
        None: no redundancy numbers, tests or covariances (counts, sums and sigma0 only).
    variance_factors : dict (observation group label) -> float, or None
        Factors that variance component estimation applied (reported with the groups).
    datum_defect : int
        Of a free network (its normal equations made regular by a minimal datum).
    tests : bool
        Compute the minimal detectable blunders and their effects (False: r and w only).
    """
    problem = structure.problem
    redundancy = redundancy_of(problem, datum_defect)
    unknowns = sum(int(p.free.sum()) for p in problem.parameter_sets.values())
    observations = sum(int(np.sum(np.isfinite(g.sigma) & g.active[:, None])) for g in problem.residual_groups)
    vtpv = 2.0 * lin.cost()
    residuals, normalized, active, labels, per_group = {}, {}, {}, {}, {}
    group_stats = []
    for g, group in enumerate(problem.residual_groups):
        raw = lin.raw_residuals[g]
        w = None if weights is None else weights[g]
        observed = np.isfinite(group.sigma) & group.active[:, None]
        with np.errstate(invalid="ignore", divide="ignore"):
            norm_v = np.where(np.isfinite(group.sigma), raw / group.sigma, np.nan)
        residuals[group.name] = raw.copy()
        normalized[group.name] = norm_v
        active[group.name] = group.active.copy()
        labels[group.name] = group.labels
        result = None
        if q is not None:
            result = observation_tests(structure, lin, q, g, sigma0_apriori, weights=w, delta0=delta0, effects=tests)
            per_group[group.name] = result
        contributions = component_contributions(group, raw, w)
        for part in group.observation_groups:
            cells = (part.rows[:, None], np.asarray(part.components)[None, :])
            mask = observed[cells]
            count = int(mask.sum())
            r_k = float(np.sum(result.redundancy[cells][mask])) if result is not None else float("nan")
            values = norm_v[cells][mask]
            factor = 1.0 if variance_factors is None else float(variance_factors.get(part.label, 1.0))
            group_stats.append(GroupStatistics(
                label=part.label, residual_group=group.name, rows=part.rows, components=part.components, count=count,
                redundancy=r_k, weighted_square_sum=float(np.sum(contributions[cells])),
                rms_normalized=float(np.sqrt(np.mean(values**2))) if count else float("nan"), variance_factor=factor))
    blocks = None
    if q is not None:
        blocks = {}
        for name, pset in problem.parameter_sets.items():
            if pset.eliminate:
                blocks[name] = q.eliminated(name)
            else:
                blocks[name] = q.reduced_block(structure.set_index[name], np.arange(len(pset)))
    return AdjustmentStatistics(
        observations=observations, unknowns=unknowns, redundancy=redundancy, weighted_square_sum=vtpv,
        sigma0=sigma0_of(vtpv, redundancy), groups=group_stats, residuals=residuals, normalized=normalized,
        active=active, labels=labels, tests=per_group if q is not None else None, cofactor_blocks=blocks,
        sigma0_apriori=sigma0_apriori, delta0=delta0, variance_components=variance_components,
        parameter_ids={name: pset.ids for name, pset in problem.parameter_sets.items()})
