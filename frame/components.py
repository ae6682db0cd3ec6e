"""Blocks as compositions of components: the points, and one component per kind of image.

A block's least-squares problem is assembled from

- :class:`BlockPoints`: every control, check and tie point (ground points first, in file order,
  then tie points in order of appearance), the rule that keeps a point only when it is seen in at
  least two images or all of its X, Y and Z are control coordinates (the observations of the other
  points are ignored), the eliminated parameter set ``points`` and the group ``control_points``
  (the course chapter's P3; with a 3 x 3 covariance block for a point whose control coordinates
  are correlated, :func:`prior_covariance`);
- image components (:class:`ImageComponent`): frame images (:class:`frame.bundle.FrameImages`:
  exterior orientation, GNSS/IMU, interior orientation, self-calibration), pushbroom strips
  (:mod:`pushbroom.linescan.bundle`), satellite images (:mod:`pushbroom.satellite.adjustment`).
  Each declares its parameter sets, its observation groups, for the approximate points the rays
  of its observations, and what it contributes to the datum and needs of it
  (:meth:`ImageComponent.datum_anchors`, :meth:`ImageComponent.check_datum`,
  :func:`check_block_datum`).

:func:`assemble` wires them: the points every component observes, the kept observations, the
components' parameter sets, the approximate points (given control coordinates, else the
linear space intersection of all rays of all components), the components' image observations,
the control points and the components' other observations (GNSS/IMU, priors), in that order.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .adjustment.manifolds import Euclidean
from .adjustment.priors import euclidean_prior_kind
from .adjustment.problem import ObservationGroup, ParameterSet, Problem, ResidualGroup
from .errors import InputError, NotSolvableError
from .intersection import intersect_points

__all__ = ["sigma_parts", "prior_covariance", "positions_of", "refuse_without_observations", "IntersectionRays",
           "ImageComponent", "DatumAnchors", "check_block_datum", "BlockPoints", "Assembly", "assemble",
           "rays_as_focal_planes"]


def sigma_parts(sigma: np.ndarray):
    """(free mask, prior sigma) from the sigma convention: nan free, 0 fixed, > 0 weighted."""
    sigma = np.asarray(sigma, dtype=float)
    free = ~(sigma == 0)
    prior = np.where(sigma > 0, sigma, np.inf)
    return free, prior


def prior_covariance(prior: np.ndarray, given, ids, what: str):
    """Covariance blocks of weighted observations: the prior sigmas with the given correlated blocks.

    C = diag(prior^2) (inf for components without an observation), with the block of the weighted
    components replaced by the given covariance where an observation has one.

    Parameters
    ----------
    prior : ndarray, shape (n, m)
        Sigmas of weighted components, inf elsewhere (:func:`sigma_parts`).
    given : ndarray, shape (n, m, m), or None
        Covariances (all nan for an observation without one).  Where given, the variances of the
        weighted components must be the squares of ``prior`` (relative 1e-9), and a component that
        is not weighted must not be correlated with another (0 or nan off the diagonal).
    ids : sequence of str
        Names of the observations, for messages.
    what : str
        What they are (``"ground point"``, ``"image"``), and where the covariance comes from.

    Returns
    -------
    ndarray (n, m, m), or None when no given block correlates two weighted components (the
    sigmas alone say everything: the uncorrelated path, unchanged).

    Raises
    ------
    InputError
        Naming the observation, the components and the values found.
    """
    if given is None:
        return None
    prior = np.asarray(prior, dtype=float)
    n, m = prior.shape
    given = np.asarray(given, dtype=float)
    if given.shape != (n, m, m):
        raise InputError(f"{what} covariance: expected shape ({n}, {m}, {m}), found {given.shape}")
    has = np.any(np.isfinite(given), axis=(1, 2))
    weighted = np.isfinite(prior)
    both = weighted[:, :, None] & weighted[:, None, :]
    off = ~np.eye(m, dtype=bool)
    axes = "XYZ" if m == 3 else [str(i) for i in range(m)]
    variance = np.einsum("nii->ni", given)
    wrong = has[:, None] & weighted & ~(np.abs(variance - prior**2) <= 1e-9 * prior**2)
    if wrong.any():
        j, i = np.argwhere(wrong)[0]
        raise InputError(f"{what} {ids[j]}: the covariance gives the variance {variance[j, i]:.6g} m^2 for {axes[i]}, "
                         f"expected the square of its sigma {prior[j, i]:.6g} m ({prior[j, i] ** 2:.6g} m^2)")
    loose = has[:, None, None] & off & ~both & ~((given == 0) | np.isnan(given))
    if loose.any():
        j, a, b = np.argwhere(loose)[0]
        free = b if weighted[j, a] else a
        raise InputError(f"{what} {ids[j]}: {axes[free]} has no observation (sigma empty or 0) but the covariance "
                         f"correlates {axes[a]} with {axes[b]} ({given[j, a, b]:.6g} m^2); expected 0 or nothing")
    correlated = has & np.any(both & off & (given != 0) & np.isfinite(given), axis=(1, 2))
    if not correlated.any():
        return None
    out = np.zeros((n, m, m))
    out[:, np.arange(m), np.arange(m)] = prior**2
    rows = np.flatnonzero(correlated)
    out[rows] = np.where(both[rows], given[rows], out[rows])
    return out


def positions_of(ids, wanted, what: str) -> np.ndarray:
    """Index into ``ids`` (unique strings) of every entry of ``wanted``, by one sorted search."""
    ids = np.asarray(ids, dtype=str)
    wanted = np.asarray(wanted, dtype=str)
    order = np.argsort(ids, kind="stable")
    at = np.minimum(np.searchsorted(ids[order], wanted), max(len(ids) - 1, 0))
    found = (ids[order][at] == wanted) if len(ids) else np.zeros(len(wanted), dtype=bool)
    if not np.all(found):
        raise InputError(f"observations: unknown {what} id {str(wanted[~found][0])!r}")
    return order[at].astype(np.int64)


def refuse_without_observations(kept: int, given: int, ignored: list, where: str) -> None:
    """Refuse a block none of whose image observations can be used (before any array is built).

    A point enters the adjustment when it is seen in at least two images or its X, Y and Z are
    all control coordinates; the observations of the other points are ignored.  When that leaves
    nothing, the block cannot be adjusted: :class:`NotSolvableError` says why and names the
    ignored points.

    Parameters
    ----------
    kept, given : int
        Observations that remain, and that were read.
    ignored : list of str
        Ids of the points left out.
    where : str
        The file of the observations, for the message.
    """
    if kept > 0:
        return
    names = ", ".join(ignored[:10]) + (" ..." if len(ignored) > 10 else "")
    raise NotSolvableError(
        f"no image observation can be used: none of the {given} observation(s) of {where} belongs to a point "
        f"seen in at least two images or with control coordinates for X, Y and Z (ignored: {len(ignored)} "
        f"point(s){': ' + names if names else ''}); add images that see the points again, or control points")


@dataclass
class IntersectionRays:
    """The rays of a component's kept observations in the form of :func:`frame.intersection.intersect_points`.

    Focal-plane coordinates ``xy_mm`` (n, 2) and, per observation (or per image with
    ``image_index``), perspective centres, object-to-image rotations M, focal lengths and principal
    points; ``sigma_mm`` (n,) weights the rays.
    """

    xy_mm: np.ndarray
    positions: np.ndarray
    rotations: np.ndarray
    focal_length_mm: np.ndarray
    principal_point_mm: np.ndarray
    sigma_mm: np.ndarray
    image_index: np.ndarray | None = None

    def valid(self) -> np.ndarray:
        """Per observation (or per ray): True where every number of its ray is finite."""
        r = self.per_observation()
        return (np.all(np.isfinite(r.xy_mm), axis=1) & np.all(np.isfinite(r.positions), axis=1)
                & np.all(np.isfinite(r.rotations.reshape(len(r.rotations), -1)), axis=1) & np.isfinite(r.sigma_mm))

    def per_observation(self) -> "IntersectionRays":
        if self.image_index is None:
            return self
        i = self.image_index
        return IntersectionRays(self.xy_mm, self.positions[i], self.rotations[i], self.focal_length_mm[i],
                                self.principal_point_mm[i], self.sigma_mm)


def rays_as_focal_planes(origin, direction, sigma_rad) -> IntersectionRays:
    """World rays (origin (n, 3), unit direction (n, 3)) as observations of ideal cameras.

    Each ray is the principal ray (x = y = 0, f = 1 mm) of a camera at ``origin`` whose rotation M
    takes ``direction`` to -z, so that the space intersection of frame images intersects them;
    ``sigma_rad`` (n,) is the ray's angular sigma (mm at f = 1 mm).
    """
    d = np.asarray(direction, dtype=float)
    z = -d
    helper = np.where((np.abs(z[:, 0]) < 0.9)[:, None], [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    x = helper - np.sum(helper * z, axis=1, keepdims=True) * z
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(z, x)
    rotations = np.stack([x, y, z], axis=1)  # rows: the camera axes in the world frame
    n = len(d)
    return IntersectionRays(np.zeros((n, 2)), np.asarray(origin, dtype=float), rotations, np.ones(n), np.zeros((n, 2)),
                            np.asarray(sigma_rad, dtype=float))


class ImageComponent:
    """One kind of image of a block (see the module docstring); subclasses fill the hooks.

    Attributes
    ----------
    observations_file : str
        Where the observations come from, for messages (``image_points.csv``).
    image_groups : list of str
        Names of the component's image-observation groups (data snooping and robust weights run
        over them).
    name : str
        Key of its results (:meth:`results`) in the block's result.
    """

    observations_file = "image_points.csv"
    image_groups: list = []
    #: Key of the component's results in the block's result (``BundleResult.components``).
    name = "images"

    def observed_point_ids(self) -> np.ndarray:
        """The point id of every observation read (kept or not)."""
        raise NotImplementedError

    def add_parameter_sets(self, problem: Problem, keep: np.ndarray) -> None:
        """The component's parameter sets; ``keep`` masks the observations the block keeps."""

    def intersection_rays(self) -> IntersectionRays | None:
        """Rays of the kept observations at the approximate parameters (None: no observations)."""
        return None

    def add_observations(self, problem: Problem, points: "BlockPoints", point_index: np.ndarray) -> None:
        """The image-observation groups; ``point_index`` (kept observations) into ``points``."""

    def add_constraints(self, problem: Problem) -> None:
        """The component's other groups (GNSS/IMU, weighted parameters), after the control points."""

    def datum_anchors(self, problem: Problem) -> "DatumAnchors | None":
        """The anchors of the datum the component's own observations give (GNSS positions), or None."""
        return None

    def check_datum(self, problem: Problem, control: "DatumAnchors", own: "DatumAnchors | None",
                    others: list) -> None:
        """Refuse (NotSolvableError) when the datum these images need is not fixed by the control
        points ``control``, the component's ``own`` anchors and the ``others`` of the block."""

    def refresh(self, problem: Problem) -> bool:
        """Re-evaluate data that depend on the adjusted values (weights, small corrections).

        Called after a solution; True when something changed enough that the block must be
        solved again with the new data (:func:`frame.bundle.solve_components`).
        """
        return False

    def results(self, problem: Problem, structure, q, sigma0: float, linearization, statistics=None):
        """The component's own results after the adjustment (None: the block's results say it all).

        ``q`` the cofactors (None without covariances), ``sigma0`` the block's, ``statistics`` the
        block's :class:`frame.adjustment.statistics.AdjustmentStatistics` (its tests are the
        component's redundancy numbers and w-tests).
        """
        return None


@dataclass
class DatumAnchors:
    """Known positions in object space that a block's datum can rest on.

    ``plan`` (n, 2) and ``height`` (m, 2): the horizontal locations of anchors of X and Y and of
    Z (control coordinates observed or fixed, GNSS positions); ``full``: how many anchor all
    three at one place (control points with X, Y and Z); ``source`` names them for messages.
    """

    plan: np.ndarray
    height: np.ndarray
    full: int = 0
    source: str = ""

    @property
    def empty(self) -> bool:
        return len(self.plan) == 0 and len(self.height) == 0

    @classmethod
    def of_set(cls, problem: Problem, set_name: str, group_name: str, source: str) -> "DatumAnchors":
        """Anchors of a parameter set whose first three coordinates are a position: the blocks
        whose X, Y (Z) are fixed, or observed by an active row of ``group_name`` (a group reading
        that set alone)."""
        pset = problem.parameter_sets[set_name]
        known = ~pset.free[:, :3]
        try:
            group = problem.group(group_name)
            rows = np.flatnonzero(group.active)
            np.logical_or.at(known, group.indices[0][rows], np.isfinite(group.sigma[rows, :3]))
        except KeyError:
            pass
        plan, height = np.all(known[:, :2], axis=1), known[:, 2]
        xy = pset.values[:, :2]
        return cls(xy[plan], xy[height], int(np.sum(plan & height)), source)


def check_block_datum(assembly: "Assembly") -> None:
    """Ask every component whether the block's datum is fixed (:meth:`ImageComponent.check_datum`).

    Each component gets the control points' anchors and those of the other components (GNSS
    positions of frame images, trajectories of strips): a datum fixed by any of them is fixed
    for all.

    Raises
    ------
    NotSolvableError
        From the first component whose observations leave the datum free, saying what is missing.
    """
    problem = assembly.problem
    control = DatumAnchors.of_set(problem, "points", "control_points", "control points")
    anchors = [c.datum_anchors(problem) for c in assembly.components]
    for k, component in enumerate(assembly.components):
        others = [a for j, a in enumerate(anchors) if j != k and a is not None and not a.empty]
        component.check_datum(problem, control, anchors[k], others)


@dataclass
class BlockPoints:
    """The points of a block (module docstring).

    Attributes
    ----------
    ids, role : ndarray of str (n,)
        Every point of the problem, ``role`` "control", "check" or "tie".
    control_sigma : ndarray (n, 3)
        Sigma convention of the control coordinates (nan for the other points).
    control_covariance : ndarray (n, 3, 3), or None
        The given covariances of correlated control coordinates (nan for the other points),
        ``GroundPointTable.covariance``.
    given_xyz : ndarray (n, 3)
        The coordinates of ground points (control and check), nan for tie points.
    ignored : list of str
        Points of the input left out (one ray, no full control).
    """

    ids: np.ndarray
    role: np.ndarray
    control_sigma: np.ndarray
    given_xyz: np.ndarray
    ignored: list = field(default_factory=list)
    control_covariance: np.ndarray | None = None

    @property
    def control_index(self) -> np.ndarray:
        return np.flatnonzero(self.role == "control")

    @property
    def check_index(self) -> np.ndarray:
        return np.flatnonzero(self.role == "check")

    def __len__(self):
        return len(self.ids)


@dataclass
class Assembly:
    """A block's problem and how its points and components map to it.

    ``keep[c]`` masks component c's observations that take part, ``point_index[c]`` gives the
    point (into ``points``) of each kept one.
    """

    problem: Problem
    points: BlockPoints
    components: list
    keep: list
    point_index: list

    def image_group_indices(self) -> list:
        names = [g.name for g in self.problem.residual_groups]
        return [names.index(n) for c in self.components for n in c.image_groups if n in names]


def _block_points(ground_points, observed: list):
    """Point ids, roles, control sigmas and covariances of all points, and each observation's point index."""
    gp_ids = np.asarray(ground_points.ids, dtype=str)
    every = np.concatenate([np.asarray(o, dtype=str) for o in observed]) if observed else np.zeros(0, str)
    unique, first = np.unique(every, return_index=True)
    ordered = unique[np.argsort(first)]
    tie_ids = ordered[~np.isin(ordered, gp_ids)]
    all_ids = np.concatenate([gp_ids, tie_ids])
    roles = np.concatenate([np.asarray(ground_points.role, dtype=str), np.full(len(tie_ids), "tie")])
    control_sigma = np.full((len(all_ids), 3), np.nan)
    control = np.asarray(ground_points.role) == "control"
    control_sigma[: len(gp_ids)] = np.where(control[:, None], ground_points.sigma, np.nan)
    given = np.full((len(all_ids), 3), np.nan)
    given[: len(gp_ids)] = ground_points.xyz
    covariance = getattr(ground_points, "covariance", None)
    if covariance is not None:
        covariance_given = np.asarray(covariance, dtype=float).reshape(len(gp_ids), 3, 3)
        covariance = np.full((len(all_ids), 3, 3), np.nan)
        covariance[: len(gp_ids)] = np.where(control[:, None, None], covariance_given, np.nan)
    return all_ids, roles, control_sigma, covariance, given, positions_of(all_ids, every, "point")


def assemble(ground_points, components: list, *, failure_note: str = "the approximate orientation") -> Assembly:
    """The problem of a block of ``components`` and ``ground_points`` (module docstring).

    Raises
    ------
    NotSolvableError
        No usable observation at all, or points the rays cannot intersect (parallel, behind).
    """
    observed = [np.asarray(c.observed_point_ids(), dtype=str) for c in components]
    all_ids, roles, control_sigma, control_covariance, given, obs_point = _block_points(ground_points, observed)
    rays = np.bincount(obs_point, minlength=len(all_ids))
    fully_observed = np.all(np.isfinite(control_sigma) & (control_sigma >= 0), axis=1)
    usable = (rays >= 2) | fully_observed
    ignored = [str(all_ids[i]) for i in np.flatnonzero(~usable & (rays > 0))]
    keep_all = usable[obs_point]
    refuse_without_observations(int(keep_all.sum()), len(obs_point), ignored,
                                " and ".join(sorted({c.observations_file for c in components})) or "the block")
    used = usable & ((rays > 0) | fully_observed)
    new_index = np.cumsum(used) - 1
    points = BlockPoints(all_ids[used], roles[used], control_sigma[used], given[used], ignored,
                         None if control_covariance is None else control_covariance[used])
    bounds = np.cumsum([0] + [len(o) for o in observed])
    keep = [keep_all[a:b] for a, b in zip(bounds[:-1], bounds[1:])]
    point_index = [new_index[obs_point[a:b][k]] for a, b, k in zip(bounds[:-1], bounds[1:], keep)]

    problem = Problem()
    for component, k in zip(components, keep):
        component.add_parameter_sets(problem, k)
    xyz = _approximate_points(points, components, point_index, failure_note)
    point_free, point_prior = sigma_parts(points.control_sigma)
    problem.add_parameter_set(ParameterSet("points", Euclidean(3), xyz, point_free, eliminate=True, ids=points.ids))
    for component, index in zip(components, point_index):
        component.add_observations(problem, points, index)
    observed_points = np.flatnonzero(np.any(np.isfinite(point_prior), axis=1))
    if len(observed_points):
        covariance = prior_covariance(
            point_prior[observed_points],
            None if points.control_covariance is None else points.control_covariance[observed_points],
            points.ids[observed_points], "ground point")
        problem.add_residual_group(ResidualGroup(
            "control_points", euclidean_prior_kind(3), ["points"], [observed_points], xyz[observed_points],
            point_prior[observed_points] if covariance is None else None, covariance=covariance,
            labels={"point": points.ids[observed_points]},
            observation_groups=[ObservationGroup("control points")]))
    for component in components:
        component.add_constraints(problem)
    return Assembly(problem, points, list(components), keep, point_index)


def _approximate_points(points: BlockPoints, components, point_index, failure_note) -> np.ndarray:
    """Given control coordinates, else the linear intersection of every ray of every component."""
    xyz = np.full((len(points), 3), np.nan)
    given = np.flatnonzero(points.role == "control")
    xyz[given] = points.given_xyz[given]
    rays, index = [], []
    for component, pi in zip(components, point_index):
        r = component.intersection_rays()
        if r is not None and len(pi):
            rays.append(r)
            index.append(pi)
    if not rays:
        return xyz
    if len(rays) == 1 and rays[0].valid().all():
        r, pi = rays[0], index[0]
    else:
        parts = [r.per_observation() for r in rays]
        r = IntersectionRays(*(np.concatenate([getattr(p, name) for p in parts]) for name in (
            "xy_mm", "positions", "rotations", "focal_length_mm", "principal_point_mm", "sigma_mm")))
        pi = np.concatenate(index)
        valid = r.valid()  # rays a component could not cast (nan) are left out
        r = IntersectionRays(*(getattr(r, name)[valid] for name in (
            "xy_mm", "positions", "rotations", "focal_length_mm", "principal_point_mm", "sigma_mm")))
        pi = pi[valid]
    inter = intersect_points(pi, r.xy_mm, r.positions, r.rotations, r.focal_length_mm, r.principal_point_mm,
                             sigma_mm=r.sigma_mm, n_points=len(points), image_index=r.image_index,
                             iterations=0)  # approximate values: the linear closest point of the rays is close enough
    need = np.isnan(xyz[:, 0])
    failed = need & ~inter.usable
    if np.any(failed):
        names = ", ".join(str(p) for p in points.ids[failed][:10])
        raise NotSolvableError(f"{int(failed.sum())} point(s) cannot be intersected from {failure_note} (parallel rays "
                               f"or behind the camera): {names}")
    xyz[need] = inter.xyz[need]
    return xyz
