"""Reader of BAL problem files (plain text or bzip2-compressed).

Layout of a file (whitespace-separated numbers)::

    num_cameras num_points num_observations
    camera_index point_index x y          (num_observations lines)
    9 values per camera                   (angle-axis rotation (3), translation (3), f, k1, k2)
    3 values per point                    (X, Y, Z)

The observation lines are checked line by line (four fields: two indices in range, two finite
numbers); the parameter values may be laid out in any number of lines (the published files have
one per line).  Every error is a :class:`frame.errors.ProjectFormatError` naming the file and the
line.
"""

from __future__ import annotations

import bz2
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ProjectFormatError

__all__ = ["BalData", "read_bal"]


@dataclass
class BalData:
    """The arrays of one BAL problem.

    Attributes
    ----------
    cameras : ndarray, shape (n_cameras, 9)
        Angle-axis rotation (rad), translation, focal length (px), k1, k2 per camera.
    points : ndarray, shape (n_points, 3)
    camera_index : ndarray of int, shape (n_observations,)
    point_index : ndarray of int, shape (n_observations,)
    observations : ndarray, shape (n_observations, 2)
        Measured image coordinates (px, origin at the principal point, BAL axes).
    path : str or None
        The file read (for messages); observation i is on line i + 2 of it.
    """

    cameras: np.ndarray
    points: np.ndarray
    camera_index: np.ndarray
    point_index: np.ndarray
    observations: np.ndarray
    path: str | None = None

    @property
    def n_cameras(self) -> int:
        return len(self.cameras)

    @property
    def n_points(self) -> int:
        return len(self.points)

    @property
    def n_observations(self) -> int:
        return len(self.observations)


def _read_text(path: Path) -> str:
    try:
        if path.suffix == ".bz2":
            with bz2.open(path, "rt", encoding="ascii") as handle:
                return handle.read()
        return path.read_text(encoding="ascii")
    except FileNotFoundError:
        raise ProjectFormatError("file not found", path) from None
    except (OSError, EOFError, UnicodeDecodeError) as exc:
        raise ProjectFormatError(f"cannot be read as a BAL problem ({exc})", path) from None


def _parse_header(line: str, path: Path):
    fields = line.split()
    if len(fields) != 3:
        raise ProjectFormatError(
            f"expected the header 'num_cameras num_points num_observations', found {line.strip()!r}", path, 1
        )
    counts = []
    for name, value in zip(("num_cameras", "num_points", "num_observations"), fields):
        try:
            count = int(value)
        except ValueError:
            raise ProjectFormatError(f"{name}: expected an integer, found {value!r}", path, 1) from None
        if count < 1:
            raise ProjectFormatError(f"{name}: expected a positive integer, found {count}", path, 1)
        counts.append(count)
    return counts


def _bad_observation_line(lines, first: int, n_cameras: int, n_points: int, path: Path):
    """Error path only: find and describe the first malformed observation line."""
    for offset, line in enumerate(lines):
        number = first + offset
        fields = line.split()
        if len(fields) != 4:
            raise ProjectFormatError(
                f"expected an observation 'camera point x y' (4 fields), found {len(fields)} field(s): {line.strip()!r}",
                path,
                number,
            )
        for name, value, limit in (("camera", fields[0], n_cameras), ("point", fields[1], n_points)):
            try:
                index = int(value)
            except ValueError:
                raise ProjectFormatError(f"{name} index: expected an integer, found {value!r}", path, number) from None
            if not 0 <= index < limit:
                raise ProjectFormatError(
                    f"{name} index: expected 0 <= index < {limit}, found {index}", path, number
                )
        for name, value in (("x", fields[2]), ("y", fields[3])):
            try:
                number_value = float(value)
            except ValueError:
                raise ProjectFormatError(f"{name}: expected a number, found {value!r}", path, number) from None
            if not np.isfinite(number_value):
                raise ProjectFormatError(f"{name}: expected a finite number, found {value!r}", path, number)
    raise ProjectFormatError("malformed observation lines", path, first)  # pragma: no cover - defensive


def _bad_value(lines, first: int, path: Path, what: str):
    """Error path only: the line of the first value that is not a finite number."""
    for offset, line in enumerate(lines):
        for value in line.split():
            try:
                ok = np.isfinite(float(value))
            except ValueError:
                ok = False
            if not ok:
                raise ProjectFormatError(f"{what}: expected a finite number, found {value!r}", path, first + offset)
    raise ProjectFormatError(f"{what}: malformed values", path, first)  # pragma: no cover - defensive


def read_bal(path) -> BalData:
    """Read a BAL problem file (``.bz2`` files are decompressed on the fly).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    BalData

    Raises
    ------
    frame.errors.ProjectFormatError
        Naming the file and line: a bad header, an observation line without four fields, an
        index that is not an integer or out of range, a value that is not a finite number, too
        few or too many parameter values.
    """
    path = Path(path)
    text = _read_text(path)
    lines = text.splitlines()
    if not lines or not lines[0].strip():
        raise ProjectFormatError("empty file: expected the header 'num_cameras num_points num_observations'", path, 1)
    n_cameras, n_points, n_observations = _parse_header(lines[0], path)
    obs_lines = lines[1 : 1 + n_observations]
    if len(obs_lines) < n_observations:
        raise ProjectFormatError(
            f"expected {n_observations} observation lines after the header, found {len(obs_lines)}",
            path,
            len(lines) + 1,
        )
    tokens = " ".join(obs_lines).split()
    if len(tokens) != 4 * n_observations:
        _bad_observation_line(obs_lines, 2, n_cameras, n_points, path)
    try:
        table = np.array(tokens, dtype=float).reshape(n_observations, 4)
    except ValueError:
        _bad_observation_line(obs_lines, 2, n_cameras, n_points, path)
    indices = table[:, :2]
    valid = (
        np.all(indices == np.round(indices), axis=1)
        & (indices[:, 0] >= 0) & (indices[:, 0] < n_cameras)
        & (indices[:, 1] >= 0) & (indices[:, 1] < n_points)
        & np.all(np.isfinite(table[:, 2:]), axis=1)
    )
    if not np.all(valid):
        first_bad = int(np.flatnonzero(~valid)[0])
        _bad_observation_line(obs_lines[first_bad:], 2 + first_bad, n_cameras, n_points, path)

    value_lines = lines[1 + n_observations :]
    first_value_line = 2 + n_observations
    expected = 9 * n_cameras + 3 * n_points
    values_text = " ".join(value_lines).split()
    if len(values_text) != expected:
        raise ProjectFormatError(
            f"expected {expected} parameter values after the observations (9 per camera for {n_cameras} "
            f"camera(s), 3 per point for {n_points} point(s)), found {len(values_text)}",
            path,
            first_value_line,
        )
    try:
        values = np.array(values_text, dtype=float)
    except ValueError:
        _bad_value(value_lines, first_value_line, path, "parameter value")
    if not np.all(np.isfinite(values)):
        _bad_value(value_lines, first_value_line, path, "parameter value")
    return BalData(
        cameras=values[: 9 * n_cameras].reshape(n_cameras, 9),
        points=values[9 * n_cameras :].reshape(n_points, 3),
        camera_index=table[:, 0].astype(np.int64),
        point_index=table[:, 1].astype(np.int64),
        observations=np.ascontiguousarray(table[:, 2:]),
        path=str(path),
    )
