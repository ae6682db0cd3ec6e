"""Omega-phi-kappa text exports: one line per image, name, X, Y, Z, omega, phi, kappa (docs/exchange-formats.md).

The camera exports of the photogrammetric packages differ only in their layout: which columns
in which order, the delimiter, the angle unit, a header line, a line that names the CRS, further
columns (a rotation matrix, accuracies).  :class:`OpkLayout` states the layout; the rest is fixed:

- lines whose first non-blank character is ``#`` are comments, blank lines are skipped;
- the first other line is a header when its ``x`` field is not a number (it is skipped: the
  columns are those of the layout, by position);
- an ``EPSG:<code>`` anywhere in a comment or the header is the file's CRS
  (:attr:`OpkFile.crs`), compared by the converter with the project's ``crs``;
- fields beyond the layout's columns are ignored, ``skip`` ignores a column in between;
- the angles are omega, phi, kappa of the project's matrix M = M_kappa M_phi M_omega
  (docs/project-format.md), in ``deg``, ``rad`` or ``gon``.

Rows become rows of ``images.csv``: position in the file's CRS (metres, or degrees in a
geographic CRS as the project reads them), attitude in degrees, the sigma columns given in the
layout or by a common GNSS and IMU sigma, else empty (free).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from frame.errors import InputError, ProjectFormatError

from .text_fields import is_plain_number, number, text_lines

__all__ = ["OpkLayout", "OpkFile", "read_opk", "opk_text", "COLUMN_NAMES", "DELIMITERS", "ANGLE_UNITS"]

#: Column names of a layout; ``skip`` ignores a field.
COLUMN_NAMES = ("image", "camera", "x", "y", "z", "omega", "phi", "kappa", "sigma_x", "sigma_y", "sigma_z",
                "sigma_omega", "sigma_phi", "sigma_kappa", "skip")
DELIMITERS = {"auto": None, "comma": ",", "tab": "\t", "space": " ", "semicolon": ";"}
#: Radians per unit.
ANGLE_UNITS = {"deg": np.pi / 180.0, "rad": 1.0, "gon": np.pi / 200.0}
_REQUIRED = ("image", "x", "y", "z", "omega", "phi", "kappa")
_EPSG = re.compile(r"\bEPSG:{1,2}\s*(\d+)", re.IGNORECASE)


@dataclass(frozen=True)
class OpkLayout:
    """The layout of an omega-phi-kappa text file.

    columns : tuple of str
        Field names in order (:data:`COLUMN_NAMES`); must hold image, x, y, z, omega, phi, kappa.
    delimiter : str
        A key of :data:`DELIMITERS`; ``auto`` splits at commas when the line holds one, else at tabs
        or semicolons, else at blanks (writing: blanks).
    angle_unit : str
        ``deg``, ``rad`` or ``gon`` (angles and their sigmas).
    """

    columns: tuple = _REQUIRED
    delimiter: str = "auto"
    angle_unit: str = "deg"

    def __post_init__(self):
        columns = tuple(self.columns)
        object.__setattr__(self, "columns", columns)
        unknown = [c for c in columns if c not in COLUMN_NAMES]
        if unknown:
            raise InputError(f"--columns: expected names of {', '.join(COLUMN_NAMES)}, found {unknown[0]!r}")
        repeated = [c for c in set(columns) if c != "skip" and columns.count(c) > 1]
        if repeated:
            raise InputError(f"--columns: expected each column once, found {repeated[0]!r} twice")
        missing = [c for c in _REQUIRED if c not in columns]
        if missing:
            raise InputError(f"--columns: expected the columns {','.join(_REQUIRED)}, found no {missing[0]!r} in "
                             f"{','.join(columns)}")
        if self.delimiter not in DELIMITERS:
            raise InputError(f"--delimiter: expected one of {', '.join(DELIMITERS)}, found {self.delimiter!r}")
        if self.angle_unit not in ANGLE_UNITS:
            raise InputError(f"--angle-unit: expected one of {', '.join(ANGLE_UNITS)}, found {self.angle_unit!r}")


@dataclass
class OpkFile:
    """What an omega-phi-kappa file holds: per image its id, camera (or ""), position, attitude (rad)
    and sigmas (m, rad; nan where not given), and the CRS it names (or None)."""

    ids: np.ndarray
    cameras: np.ndarray
    position: np.ndarray
    opk_rad: np.ndarray
    sigma: np.ndarray
    crs: str | None = None
    lines: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


def _split(line: str, delimiter: str) -> list:
    separator = DELIMITERS[delimiter]
    if separator is None:
        separator = next((s for s in (",", "\t", ";") if s in line), None)
    if separator is None or separator == " ":
        return line.split()
    return [f.strip() for f in line.split(separator)]


def read_opk(path, layout: OpkLayout, *, gnss_sigma_m: float | None = None,
             imu_sigma_deg: float | None = None) -> OpkFile:
    """Read an omega-phi-kappa file (module docstring); one line per image.

    ``gnss_sigma_m`` / ``imu_sigma_deg`` give every image these sigmas where the layout has no
    sigma column.  Refusals name the file, the line and the column.
    """
    from ..project.schema import ANGLE_DEG, COORDINATE_M, sigma_range

    path = Path(path)
    lines = text_lines(path, "expected an omega-phi-kappa text file, found none")
    crs, rows, numbers = None, [], []
    header_seen = False
    x_field = layout.columns.index("x")
    for k, line in enumerate(lines):  # one line per image
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#") or not header_seen and not rows and not _is_number(_split(stripped, layout.delimiter),
                                                                                       x_field):
            match = _EPSG.search(stripped)
            if match and crs is None:
                crs = f"EPSG:{match.group(1)}"
            header_seen = header_seen or not stripped.startswith("#")
            continue
        fields = _split(stripped, layout.delimiter)
        if len(fields) < len(layout.columns):
            raise ProjectFormatError(f"expected at least {len(layout.columns)} fields ({','.join(layout.columns)}), "
                                     f"found {len(fields)}", path=path, line=k + 1)
        rows.append(fields)
        numbers.append(k + 1)
    if not rows:
        raise ProjectFormatError("expected one line per image, found none", path=path)
    column = {name: i for i, name in enumerate(layout.columns) if name != "skip"}
    unit = ANGLE_UNITS[layout.angle_unit]

    def values(name, range_, angle=False, sigma=False):
        out = np.empty(len(rows))
        for r, (fields, line) in enumerate(zip(rows, numbers)):
            cell = fields[column[name]]
            if sigma and cell == "":
                out[r] = np.nan
                continue
            value = number(cell, path, line, name)
            degrees = value * unit * 180.0 / np.pi if angle else value
            if not range_.accepts(np.array([degrees]))[0]:
                raise ProjectFormatError(f"expected {range_.expected()}, found {cell!r}", path=path, line=line,
                                         column=name)
            out[r] = value * unit if angle else value
        return out

    position = np.column_stack([values(c, COORDINATE_M) for c in "xyz"])
    opk = np.column_stack([values(c, ANGLE_DEG, angle=True) for c in ("omega", "phi", "kappa")])
    sigma = np.full((len(rows), 6), np.nan)
    for k, name in enumerate(("sigma_x", "sigma_y", "sigma_z", "sigma_omega", "sigma_phi", "sigma_kappa")):
        if name in column:
            sigma[:, k] = values(name, sigma_range("deg" if k >= 3 else "m"), angle=k >= 3, sigma=True)
        elif k < 3 and gnss_sigma_m is not None:
            sigma[:, k] = gnss_sigma_m
        elif k >= 3 and imu_sigma_deg is not None:
            sigma[:, k] = np.radians(imu_sigma_deg)
    ids = np.array([fields[column["image"]] for fields in rows], dtype=str)
    empty = np.flatnonzero(ids == "")
    if empty.size:
        raise ProjectFormatError("expected an image id, found an empty field", path=path, line=numbers[empty[0]],
                                 column="image")
    cameras = np.array([fields[column["camera"]] if "camera" in column else "" for fields in rows], dtype=str)
    return OpkFile(ids, cameras, position, opk, sigma, crs, np.array(numbers, dtype=np.int64))


def _is_number(fields: list, index: int) -> bool:
    return index < len(fields) and is_plain_number(fields[index])


def opk_text(ids, cameras, position, opk_rad, sigma, layout: OpkLayout, crs: str | None = None) -> str:
    """The images in the layout: a comment line naming the columns, units and CRS, then one line per image.

    ``sigma`` (n, 6) in m and rad (nan: empty field) or None; ``skip`` columns are written empty.
    Numbers with the shortest text that reads back exactly.
    """
    unit = ANGLE_UNITS[layout.angle_unit]
    separator = {"auto": " ", "space": " "}.get(layout.delimiter, DELIMITERS[layout.delimiter])
    sigma = np.full((len(ids), 6), np.nan) if sigma is None else np.asarray(sigma, dtype=float)
    data = {"x": position[:, 0], "y": position[:, 1], "z": position[:, 2], "omega": opk_rad[:, 0] / unit,
            "phi": opk_rad[:, 1] / unit, "kappa": opk_rad[:, 2] / unit}
    for k, name in enumerate(("sigma_x", "sigma_y", "sigma_z", "sigma_omega", "sigma_phi", "sigma_kappa")):
        data[name] = sigma[:, k] / (unit if k >= 3 else 1.0)
    text = {"image": [str(v) for v in ids], "camera": [str(v) for v in cameras]}
    for name in ("image", "camera"):
        for value in text[name] if name in layout.columns else []:
            if not value or (separator == " " and any(c.isspace() for c in value)) or separator in value:
                raise InputError(f"an {name} id of the project cannot be one field of this layout: {value!r} (holds the "
                                 f"delimiter or a blank); choose another --delimiter")
    columns = []
    for name in layout.columns:
        if name in text:
            columns.append(text[name])
        elif name == "skip":
            columns.append([""] * len(ids))
        else:
            columns.append(["" if not np.isfinite(v) else repr(float(v)) for v in data[name]])
    head = f"# {separator.join(layout.columns)}  (angles in {layout.angle_unit}"
    head += f"; crs {crs})" if crs else ")"
    body = "\n".join(map(separator.join, zip(*columns)))
    return head + "\n" + body + ("\n" if body else "")
