"""The CSV files of the point commands: one reader, one writer and one number format for all.

The point commands are ``rpc project``, ``rpc localize``, ``rpc refine`` (its control and check
points) and ``georef --to-image`` / ``--to-ground``.  Their files follow the project's CSV
format (comma-separated, one header line, ``#`` comments), read by the command's schema of
:mod:`pushbroom.project.schema`:

- input: the schema's columns, an optional ``point`` (without it the points are named by their
  row numbers, from 0) and any further columns, which ``refine`` ignores and the other commands
  keep;
- output: ``point``, the computed columns, ``status`` (the command's status vocabulary), then the
  further columns of the input with their text unchanged; one whose name the output already
  uses is written as ``input_<name>`` (the measured ``col,row`` of a control file that is
  projected as it is);
- numbers: fixed decimals per quantity, :data:`PIXEL_FORMAT` (1e-6 px), :data:`DEGREE_FORMAT`
  (1e-10 deg, about 0.01 mm on the ground), :data:`METRE_FORMAT` (0.1 mm), written by
  :func:`pushbroom.project.outputs.csv_text` as every result CSV; a number that is not finite is
  an empty cell (the status says why).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["PIXEL_FORMAT", "DEGREE_FORMAT", "METRE_FORMAT", "PointFile", "read_point_file", "point_file_text",
           "write_output"]

#: Pixels: 1e-6 px, far below any measurement.
PIXEL_FORMAT = "%.6f"
#: Degrees of longitude and latitude: 1e-10 deg, 0.011 mm of latitude.
DEGREE_FORMAT = "%.10f"
#: Metres (heights, projected and Cartesian coordinates): 0.1 mm.
METRE_FORMAT = "%.4f"


@dataclass
class PointFile:
    """A point file as read.

    Attributes
    ----------
    path : Path
    ids : ndarray of str (n,)
        The ``point`` column, else the row numbers from 0.
    values : dict of str to ndarray (n,)
        The schema's columns that the file has, read by their cells (``point`` excluded).
    extra : dict of str to ndarray of str (n,)
        The further columns in file order, their cells' text as read.
    """

    path: Path
    ids: np.ndarray
    values: dict
    extra: dict

    def __len__(self) -> int:
        return len(self.ids)


def read_point_file(path, schema) -> PointFile:
    """Read the point file ``path`` by ``schema`` (a :class:`pushbroom.project.validation.CsvSchema`
    accepting further columns); refusals name the file, the line and the column."""
    table = schema.read_file(path)
    values = {c.name: schema.values(table, c.name) for c in schema.columns if table.has(c.name)}
    ids = values.pop("point", None)
    if ids is None:
        ids = np.array([str(i) for i in range(len(table))])
    extra = {name: table.columns[name] for name in schema.extra_names(table)}
    return PointFile(Path(path), np.asarray(ids, dtype=str), values, extra)


def _text_cell(text: str) -> str:
    """A text cell as CSV: quoted when it holds a comma, a quote or leading/trailing blanks."""
    text = str(text)
    if any(c in text for c in ',"\n\r') or text != text.strip():
        return '"' + text.replace('"', '""') + '"'
    return text


def _output_name(name: str, taken: set) -> str:
    while name in taken:
        name = f"input_{name}"
    return name


def point_file_text(points: PointFile, computed, status_names) -> str:
    """The output CSV: ``point``, the ``computed`` columns, ``status``, the input's further columns.

    Parameters
    ----------
    points : PointFile
    computed : sequence of (name, values (n,), format)
        Formats :data:`PIXEL_FORMAT`, :data:`DEGREE_FORMAT`, :data:`METRE_FORMAT`; a value
        that is not finite is an empty cell.
    status_names : sequence of str (n,)
    """
    from ..project.outputs import csv_text

    header = ["point"] + [name for name, _, _ in computed] + ["status"]
    columns = [[_text_cell(i) for i in points.ids]] + [np.asarray(v, dtype=float).ravel() for _, v, _ in computed]
    columns.append(list(status_names))
    formats = ["s"] + [fmt for _, _, fmt in computed] + ["s"]
    taken = set(header)
    for name, texts in points.extra.items():
        name = _output_name(name, taken)
        taken.add(name)
        header.append(name)
        columns.append([_text_cell(t) for t in texts])
        formats.append("s")
    return csv_text(header, columns, formats)


def write_output(text: str, out) -> None:
    """``text`` to the file ``out`` (replaced atomically: a failure leaves what was there), or to
    standard output when ``out`` is None."""
    if out:
        from ..project.atomic import write_files_atomically

        out = Path(out)
        write_files_atomically(out.parent if str(out.parent) else Path("."), {out.name: text})
    else:
        sys.stdout.write(text)
