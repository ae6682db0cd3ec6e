"""Line datation: the recording time of every row of a line-scanner image.

The rows of an image are recorded in segments of constant line rate (one segment for most
sensors; a table of row times; the multi-rate segments of a CSM ISD).  Within segment k, which
starts at row ``r_k``,

    t(row) = t_k + T_k (row - r_k),        T_k > 0 the line period of the segment,

and the segment of a row is the last one with r_k <= row (the first one for rows before r_0,
the last one beyond the end: both extrapolate).  Times increase with the row: T_k > 0 and a
segment starts no earlier than the previous one ends.  ``row(t)`` is the inverse; a time that
falls in a gap between two segments belongs to the row where the later segment starts.

Rows are those of docs/project-format.md: (col, row) = (0, 0) is the centre of the top-left
pixel, so an image of ``n_rows`` rows covers rows -0.5 .. n_rows - 0.5 and the time span
t(-0.5) .. t(n_rows - 0.5).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frame.errors import InputError

__all__ = ["LineDatation"]


def _vector(name, value):
    array = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
    if array.size == 0 or not np.all(np.isfinite(array)):
        raise InputError(f"LineDatation: {name} must be finite numbers, found {value!r}")
    return array


@dataclass(frozen=True)
class LineDatation:
    """Row -> time of one image (see the module docstring).

    Attributes
    ----------
    start_rows : ndarray (k,)
        First row r_k of each segment, strictly increasing.
    start_times_s : ndarray (k,)
        t_k, seconds on the trajectory's time axis.
    periods_s : ndarray (k,)
        Line period T_k > 0 of each segment.
    n_rows : int or None
        Image height in rows (None where unknown: the time span is then the trajectory's).
    """

    start_rows: np.ndarray
    start_times_s: np.ndarray
    periods_s: np.ndarray
    n_rows: int | None = None

    def __post_init__(self):
        rows = _vector("start_rows", self.start_rows)
        times = _vector("start_times_s", self.start_times_s)
        periods = _vector("periods_s", self.periods_s)
        if not (len(rows) == len(times) == len(periods)):
            raise InputError(f"LineDatation: one start row, start time and period per segment, found "
                             f"{len(rows)}, {len(times)} and {len(periods)}")
        if np.any(periods <= 0):
            raise InputError(f"LineDatation: every line period must be > 0, found {periods[periods <= 0][0]!r}")
        if np.any(np.diff(rows) <= 0):
            raise InputError("LineDatation: the segments' start rows must increase strictly")
        ends = times[:-1] + periods[:-1] * np.diff(rows)
        if np.any(times[1:] < ends - 1e-12 * np.maximum(np.abs(ends), 1.0)):
            k = int(np.flatnonzero(times[1:] < ends - 1e-12 * np.maximum(np.abs(ends), 1.0))[0])
            raise InputError(f"LineDatation: segment {k + 1} starts at t = {times[k + 1]!r}, before segment {k} "
                             f"ends (t = {ends[k]!r}): times must increase with the row")
        n_rows = self.n_rows
        if n_rows is not None:
            if isinstance(n_rows, bool) or int(n_rows) != n_rows or n_rows < 1:
                raise InputError(f"LineDatation: n_rows must be a positive integer or None, found {n_rows!r}")
            n_rows = int(n_rows)
        object.__setattr__(self, "start_rows", rows)
        object.__setattr__(self, "start_times_s", times)
        object.__setattr__(self, "periods_s", periods)
        object.__setattr__(self, "n_rows", n_rows)

    # -- constructors ---------------------------------------------------------------------
    @classmethod
    def constant_rate(cls, time0_s: float, line_period_s: float, n_rows: int | None = None) -> "LineDatation":
        """t(row) = time0 + row * line_period (row 0 at time0)."""
        return cls(np.array([0.0]), np.array([float(time0_s)]), np.array([float(line_period_s)]), n_rows)

    @classmethod
    def from_time_table(cls, rows, times_s, n_rows: int | None = None) -> "LineDatation":
        """Times of some rows, linear in between (and extrapolated with the first and last interval)."""
        rows = _vector("rows", rows)
        times = _vector("times_s", times_s)
        if len(rows) < 2 or len(rows) != len(times):
            raise InputError(f"LineDatation: a time table needs at least 2 rows with one time each, found "
                             f"{len(rows)} rows and {len(times)} times")
        if np.any(np.diff(rows) <= 0) or np.any(np.diff(times) <= 0):
            raise InputError("LineDatation: the rows and times of a time table must increase strictly")
        return cls(rows[:-1], times[:-1], np.diff(times) / np.diff(rows), n_rows)

    # -- the map and its inverse ----------------------------------------------------------
    def _segment_of_row(self, row):
        return np.clip(np.searchsorted(self.start_rows, row, side="right") - 1, 0, len(self.start_rows) - 1)

    def time(self, row):
        """t(row) in seconds (any shape)."""
        row = np.asarray(row, dtype=float)
        k = self._segment_of_row(row)
        return self.start_times_s[k] + self.periods_s[k] * (row - self.start_rows[k])

    def row(self, time_s):
        """The inverse of :meth:`time` (any shape)."""
        t = np.asarray(time_s, dtype=float)
        k = np.clip(np.searchsorted(self.start_times_s, t, side="right") - 1, 0, len(self.start_rows) - 1)
        row = self.start_rows[k] + (t - self.start_times_s[k]) / self.periods_s[k]
        # a time in the gap after segment k ends belongs to the start of segment k + 1
        following = np.minimum(k + 1, len(self.start_rows) - 1)
        in_gap = (k + 1 < len(self.start_rows)) & (row > self.start_rows[following])
        return np.where(in_gap, self.start_rows[following], row)

    def period(self, row):
        """Local line period dt/drow (s) at ``row``."""
        return self.periods_s[self._segment_of_row(np.asarray(row, dtype=float))]

    @property
    def row_span(self):
        """(-0.5, n_rows - 0.5), or None when the image height is unknown."""
        return None if self.n_rows is None else (-0.5, self.n_rows - 0.5)

    @property
    def time_span(self):
        """(t(-0.5), t(n_rows - 0.5)) in seconds, or None when the image height is unknown."""
        span = self.row_span
        return None if span is None else (float(self.time(span[0])), float(self.time(span[1])))

    def shifted(self, seconds: float) -> "LineDatation":
        """The same datation on a time axis shifted by ``seconds`` (t' = t + seconds)."""
        return LineDatation(self.start_rows, self.start_times_s + float(seconds), self.periods_s, self.n_rows)
