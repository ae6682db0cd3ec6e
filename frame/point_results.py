"""The adjusted points of a solved block and their comparison with the given control and check coordinates.

Every block adjustment (frame, line scanner, with satellite images or not) ends alike: the
adjusted coordinates of its points with their posterior sigmas (0 where a coordinate is fixed,
nan for a point data snooping dropped: it is not determined at all), and, per control and per
check point, the difference adjusted - given per axis with the point's posterior sigma
(:class:`PointDifferences`), summarised as the ISPRS 1980 table (RMSE and maximum absolute
difference per axis, :func:`frame.adjustment.accuracy.difference_table`).

For control points the difference is the residual of their coordinate observation
(v = adjusted - given, the ``control_points`` group of :mod:`frame.components`); its Baarda w and
minimal detectable blunder come from the core's tests and are carried with the listing.  Check
points are withheld: their difference is adjusted - withheld.  Differences are in the
computation frame (the project's own axes for ``crs = "local"``, east-north-up at the block
centre otherwise), in metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .adjustment.accuracy import difference_table

__all__ = ["PointDifferences", "PointResults", "point_results", "CONTROL_GROUP"]

#: The residual group of the control point coordinate observations (frame.components).
CONTROL_GROUP = "control_points"


@dataclass
class PointDifferences:
    """Per point of one role (control or check): adjusted - given, with the posterior sigma.

    Attributes
    ----------
    role : str
        ``"control"`` or ``"check"``.
    ids : ndarray of str (n,)
    adjusted, given : ndarray (n, 3)
        Coordinates in the computation frame (m).
    sigma : ndarray (n, 3)
        Posterior standard deviation of each adjusted coordinate (m); 0 where it is fixed, nan
        where no cofactors were computed.
    fixed : ndarray of bool (n, 3)
        Coordinates held fixed (a sigma of 0 in ground_points.csv).
    w, mdb, redundancy : ndarray (n, 3) or None
        Control points: Baarda's w, the minimal detectable blunder (m) and the redundancy number
        of each coordinate observation (nan where it is not controlled or not observed); None
        for check points and without cofactors.
    """

    role: str
    ids: np.ndarray
    adjusted: np.ndarray
    given: np.ndarray
    sigma: np.ndarray
    fixed: np.ndarray
    w: np.ndarray | None = None
    mdb: np.ndarray | None = None
    redundancy: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def difference(self) -> np.ndarray:
        """adjusted - given (n, 3), m."""
        return self.adjusted - self.given

    def table(self) -> dict:
        """``{"rmse": {axis: m}, "max_abs": {axis: m}}`` of the differences (the ISPRS 1980 table)."""
        out = difference_table(self.adjusted, self.given)
        return {"rmse": out["rmse"], "max_abs": out["max_abs"]}


@dataclass
class PointResults:
    """The points of a solved block: coordinates and sigmas (n, 3), and the control and check listings."""

    xyz: np.ndarray
    sigma: np.ndarray
    control_points: PointDifferences | None
    check_points: PointDifferences | None


def point_results(problem, statistics, point_ids, control_index, check_index, dropped, ground_points) -> PointResults:
    """The adjusted points and their comparison with the given coordinates (module docstring).

    Parameters
    ----------
    problem : Problem
        Solved; its parameter set ``points``.
    statistics : AdjustmentStatistics
        Its ``cofactor_blocks`` None: sigmas nan (covariances switched off).
    point_ids : ndarray of str
        The ids of the rows of the ``points`` set.
    control_index, check_index : ndarray of int
        Rows of the control and check points.
    dropped : list of dict
        Points data snooping took out (key ``index``): nan coordinates, left out of the listings.
    ground_points : GroundPointTable
        The given coordinates (computation frame).
    """
    pts = problem.parameter_sets["points"]
    sigma = statistics.sigmas("points") if statistics.cofactor_blocks is not None else np.full((len(pts), 3), np.nan)
    # Zero sigmas of fixed coordinates are exact; dropped points are not determined at all.
    sigma = np.where(pts.free, sigma, 0.0)
    xyz = pts.values.copy()
    lost = np.array([d["index"] for d in dropped], dtype=np.int64)
    sigma[lost] = np.nan
    xyz[lost] = np.nan
    given_row = {str(p): k for k, p in enumerate(ground_points.ids)}
    point_ids = np.asarray(point_ids, dtype=str)

    def listing(indices, role):
        indices = np.setdiff1d(np.asarray(indices, dtype=np.int64), lost)
        if len(indices) == 0:
            return None
        ids = point_ids[indices]
        given = ground_points.xyz[[given_row[p] for p in ids]]
        out = PointDifferences(role, ids, xyz[indices], np.asarray(given, dtype=float), sigma[indices],
                               ~pts.free[indices])
        if role == "control":
            out.w, out.mdb, out.redundancy = _control_tests(problem, statistics, ids)
        return out

    return PointResults(xyz, sigma, listing(control_index, "control"), listing(check_index, "check"))


def _control_tests(problem, statistics, ids):
    """w, MDB (m) and redundancy number (n, 3) of the coordinate observations of control points ``ids``."""
    if statistics.tests is None or CONTROL_GROUP not in statistics.tests:
        return None, None, None
    labels = np.asarray(statistics.labels[CONTROL_GROUP]["point"], dtype=str)
    row_of = {p: k for k, p in enumerate(labels)}
    tests = statistics.tests[CONTROL_GROUP]
    sigma = problem.group(CONTROL_GROUP).sigma
    rows = np.array([row_of.get(p, -1) for p in ids], dtype=np.int64)
    out = []
    for values in (tests.w, tests.mdb, tests.redundancy):
        picked = np.full((len(ids), 3), np.nan)
        found = rows >= 0
        picked[found] = values[rows[found]]
        # a coordinate without an observation (free in ground_points.csv) has no test
        picked[found] = np.where(np.isfinite(sigma[rows[found]]), picked[found], np.nan)
        out.append(picked)
    return tuple(out)
