"""PAT-B exchange files: image coordinates (``.im``), control points (``.con``), orientations (``.ori``).

The files of the PAT-B bundle block adjustment, as the aerial-triangulation packages of the field
still exchange them (docs/exchange-formats.md, with what was verified against which public
description):

- **.im** (image coordinates): per photo a header record ``photo c`` (the photo id, then the
  camera constant in mm; further fields ignored), one record ``point x y`` per measured point
  (mm, further fields ignored), and a record ``-99`` that ends the photo.  The coordinates are
  *refined* photo coordinates: relative to the principal point, x right and y up, corrected for
  the lens (the collinearity sees them as ideal).  Reading a photo needs its camera; writing
  applies the camera's own corrections (``x + dx(x)`` of its self-calibration values) so that
  what is written is what the adjustment uses.
- **.con** (control points): one record ``point X Y Z`` (m) per point, an optional ``-99`` at the
  end; every point is full XYZ control (the sigmas come from the converter).
- **.ori** (orientations): three records per photo, Fortran formats ``I16,16x,3F16.5`` (photo
  number, X0, Y0, Z0), ``5F16.12`` (a11, a12, a13, a21, a22) and ``4F16.12`` (a23, a31, a32,
  a33): the rotation matrix A = (a_ij), by default the rotation from the image into object space
  (X - X0 = λ A x), i.e. A = M^T of the project's M (``matrix="image_from_object"`` reads and
  writes A = M for files written the other way).

Fields are read by blanks (well-formed fixed-format records split the same way); records are
read in bulk where the file can be long (.im: the fields of all point records in one numpy
call), and every refusal names the file, the line and the field.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from frame.errors import InputError, ProjectFormatError
from frame.rotation import opk_from_rotation, rotation_matrix

from .text_fields import is_plain_number, number, text_lines

__all__ = ["PatbPhotos", "read_image_coordinates", "image_coordinates_text", "read_control_points",
           "control_points_text", "read_orientations", "orientations_text", "MATRIX_CONVENTIONS", "END"]

END = "-99"
MATRIX_CONVENTIONS = ("object_from_image", "image_from_object")
#: Largest |A A^T - I| and smallest det accepted for a rotation matrix read with 12 decimals.
_ORTHONORMAL = 1e-6


def _lines(path: Path, what: str) -> list:
    return text_lines(path, f"expected a PAT-B {what} file, found none")


def _columns_as_floats(tokens: np.ndarray, numbers: np.ndarray, path: Path, names: tuple) -> np.ndarray:
    """Columns of text (n, k) as floats in one call; on failure the first bad field is named."""
    try:  # numpy, like float(), reads 1_0 and full-width digits: only plain numbers go the fast way
        values = tokens.astype(float) if all(map(is_plain_number, tokens.ravel().tolist())) else None
    except ValueError:
        values = None
    if values is None or not np.all(np.isfinite(values)):
        for r in range(len(tokens)):
            for c, name in enumerate(names):
                number(str(tokens[r, c]), path, int(numbers[r]), name)
    return values


# --------------------------------------------------------------------------------------------- .im


@dataclass
class PatbPhotos:
    """The records of a .im file: per photo its id, camera constant (nan if absent) and header line; per
    point record its photo (index), point id, x, y (mm, principal-point system) and line."""

    ids: np.ndarray
    camera_constant_mm: np.ndarray
    header_lines: np.ndarray
    photo: np.ndarray
    point_ids: np.ndarray
    xy_mm: np.ndarray
    lines: np.ndarray
    path: Path


def read_image_coordinates(path) -> PatbPhotos:
    """A .im file (module docstring): photo blocks ended by ``-99``; a second ``-99`` ends the file."""
    path = Path(path)
    lines = _lines(path, "image coordinate")
    split = list(map(str.split, lines))
    header, photo_header, point_rows = True, [], []
    end_of_data = None
    for k, fields in enumerate(split):  # a state per record: header, points, end (C-level splits above)
        if not fields:
            continue
        if end_of_data is not None:
            raise ProjectFormatError(f"expected nothing after the end of the data ({END} {END} on line {end_of_data}), "
                                     f"found {lines[k].strip()!r}", path=path, line=k + 1)
        if fields[0] == END and len(fields) == 1:
            if header:
                end_of_data = k + 1
            header = True
            continue
        if header:
            photo_header.append(k)
            header = False
            continue
        if len(fields) < 3:
            raise ProjectFormatError(f"expected a point record 'point x y', found {len(fields)} field(s) (a photo "
                                     f"ends with a line {END})", path=path, line=k + 1)
        point_rows.append(k)
    if not photo_header:
        raise ProjectFormatError("expected photo blocks ('photo c', 'point x y' records, '-99'), found none", path=path)
    if not header:
        raise ProjectFormatError(f"expected the last photo to end with a line {END}, found the end of the file",
                                 path=path, line=len(lines))
    headers = np.array(photo_header, dtype=np.int64)
    rows = np.array(point_rows, dtype=np.int64)
    ids = np.array([split[h][0] for h in headers], dtype=str)
    # the camera constant is optional, and some writers put a camera name there instead: not a number, not read
    constant = np.array([float(split[h][1]) if len(split[h]) > 1 and is_plain_number(split[h][1]) else np.nan
                         for h in headers])
    bad = np.flatnonzero(~np.isfinite(constant) & np.array([len(split[h]) > 1 and is_plain_number(split[h][1])
                                                            for h in headers], dtype=bool))
    if bad.size:
        raise ProjectFormatError(f"expected a finite camera constant, found {split[headers[bad[0]]][1]!r}", path=path,
                                 line=int(headers[bad[0]]) + 1, column="c")
    photo = np.searchsorted(headers, rows) - 1
    tokens = np.array([split[r][:3] for r in rows], dtype=str).reshape(-1, 3)
    xy = _columns_as_floats(tokens[:, 1:], rows + 1, path, ("x", "y"))
    _check_unique_photos(ids, headers, path)
    return PatbPhotos(ids, constant, headers + 1, photo, tokens[:, 0].copy(), xy.reshape(-1, 2), rows + 1, path)


def _check_unique_photos(ids: np.ndarray, headers: np.ndarray, path: Path) -> None:
    seen = {}
    for photo_id, line in zip(ids.tolist(), (headers + 1).tolist()):
        if photo_id in seen:
            raise ProjectFormatError(f"expected each photo once, found {photo_id!r} again (first on line "
                                     f"{seen[photo_id]})", path=path, line=line, column="photo")
        seen[photo_id] = line


def image_coordinates_text(photo_ids, camera_constants_mm, point_ids, photo_index, xy_mm) -> str:
    """A .im file: photos in the order of ``photo_ids``, each with its points (``photo_index`` into them)."""
    for name, values in (("photo", photo_ids), ("point", point_ids)):
        bad = [v for v in np.asarray(values, dtype=str).tolist() if not v or any(c.isspace() for c in v) or v == END]
        if bad:
            raise InputError(f"a {name} id must be one PAT-B field (no blanks, not {END}), found {bad[0]!r}")
    order = np.argsort(photo_index, kind="stable")
    counts = np.bincount(photo_index, minlength=len(photo_ids))
    start = np.concatenate([[0], np.cumsum(counts)])
    point_lines = [f"{p} {x:.6f} {y:.6f}" for p, (x, y) in zip(np.asarray(point_ids, dtype=str)[order].tolist(),
                                                              np.asarray(xy_mm)[order].tolist())]
    out = []
    for i, (photo, c) in enumerate(zip(np.asarray(photo_ids, dtype=str).tolist(), camera_constants_mm)):
        out.append(f"{photo} {float(c):.6f}")
        out.extend(point_lines[start[i]:start[i + 1]])
        out.append(END)
    return "\n".join(out) + "\n"


# --------------------------------------------------------------------------------------------- .con


def read_control_points(path):
    """A .con file: (point ids, XYZ (n, 3), lines)."""
    path = Path(path)
    lines = _lines(path, "control point")
    ids, xyz, numbers = [], [], []
    ended = None
    for k, line in enumerate(lines):  # one record per control point: few
        fields = line.split()
        if not fields:
            continue
        if ended is not None:
            raise ProjectFormatError(f"expected nothing after the end record {END} (line {ended}), found "
                                     f"{line.strip()!r}", path=path, line=k + 1)
        if fields == [END]:
            ended = k + 1
            continue
        if len(fields) < 4:
            raise ProjectFormatError(f"expected a control point record 'point X Y Z', found {len(fields)} field(s)",
                                     path=path, line=k + 1)
        ids.append(fields[0])
        xyz.append([number(t, path, k + 1, c) for t, c in zip(fields[1:4], "XYZ")])
        numbers.append(k + 1)
    seen = {}
    for point, line in zip(ids, numbers):
        if point in seen:
            raise ProjectFormatError(f"expected each control point once, found {point!r} again (first on line "
                                     f"{seen[point]})", path=path, line=line, column="point")
        seen[point] = line
    return np.array(ids, dtype=str), np.array(xyz, dtype=float).reshape(-1, 3), np.array(numbers, dtype=np.int64)


def control_points_text(point_ids, xyz) -> str:
    """A .con file: ``point X Y Z`` (mm precision ample: 1e-6 m written) and the end record."""
    rows = [f"{p} {x:.6f} {y:.6f} {z:.6f}" for p, (x, y, z) in zip(np.asarray(point_ids, dtype=str).tolist(),
                                                                  np.asarray(xyz, dtype=float).tolist())]
    for p in np.asarray(point_ids, dtype=str).tolist():
        if not p or any(c.isspace() for c in p) or p == END:
            raise InputError(f"a point id must be one PAT-B field (no blanks, not {END}), found {p!r}")
    return "\n".join(rows + [END]) + "\n"


# --------------------------------------------------------------------------------------------- .ori


def _matrix_to_m(a: np.ndarray, matrix: str) -> np.ndarray:
    if matrix not in MATRIX_CONVENTIONS:
        raise InputError(f"--patb-matrix: expected one of {', '.join(MATRIX_CONVENTIONS)}, found {matrix!r}")
    return np.swapaxes(a, -1, -2) if matrix == "object_from_image" else a


def read_orientations(path, matrix: str = "object_from_image"):
    """A .ori file: (photo ids, X0 (n, 3), omega-phi-kappa (n, 3) rad, lines of the first records).

    Records in threes (module docstring); an optional ``-99`` ends the file.  A matrix that is not a
    rotation (orthonormal to 1e-6, determinant +1) is refused naming its first record's line.
    """
    path = Path(path)
    lines = _lines(path, "orientation")
    records = [(k, line.split()) for k, line in enumerate(lines) if line.split()]
    if records and records[-1][1] == [END]:
        records = records[:-1]
    if len(records) % 3:
        k = records[len(records) // 3 * 3][0]
        raise ProjectFormatError(f"expected three records per photo (photo X0 Y0 Z0; a11 a12 a13 a21 a22; a23 a31 a32 "
                                 f"a33), found {len(records) % 3} record(s) of an incomplete photo", path=path, line=k + 1)
    ids, centre, a, numbers, matrix_lines = [], [], [], [], []
    expected = (4, 5, 4)
    names = (("photo", "X0", "Y0", "Z0"), ("a11", "a12", "a13", "a21", "a22"), ("a23", "a31", "a32", "a33"))
    for p in range(len(records) // 3):  # per photo
        group = records[3 * p:3 * p + 3]
        values = []
        for (k, fields), count, labels in zip(group, expected, names):
            if len(fields) != count:
                raise ProjectFormatError(f"expected {count} fields ({' '.join(labels)}), found {len(fields)}",
                                         path=path, line=k + 1)
            values += [number(t, path, k + 1, c) for t, c in zip(fields, labels) if c != "photo"]
        ids.append(group[0][1][0])
        centre.append(values[:3])
        a.append(values[3:])
        numbers.append(group[0][0] + 1)
        matrix_lines.append(group[1][0] + 1)
    a = np.array(a, dtype=float).reshape(-1, 3, 3)
    m = _matrix_to_m(a, matrix)
    product = np.einsum("nij,nkj->nik", m, m) - np.eye(3)
    bad = np.flatnonzero((np.abs(product).reshape(len(m), -1).max(axis=1) > _ORTHONORMAL) | (np.linalg.det(m) <= 0))
    if bad.size:
        k = bad[0]
        raise ProjectFormatError(f"expected a rotation matrix (orthonormal to {_ORTHONORMAL:g}, determinant +1) for photo "
                                 f"{ids[k]!r}, found deviations of {np.abs(product[k]).max():.3g} and determinant "
                                 f"{np.linalg.det(m[k]):.9g}", path=path, line=int(matrix_lines[k]), column="a11")
    omega, phi, kappa = opk_from_rotation(m)
    seen = {}
    for photo, line in zip(ids, numbers):
        if photo in seen:
            raise ProjectFormatError(f"expected each photo once, found {photo!r} again (first on line {seen[photo]})",
                                     path=path, line=line, column="photo")
        seen[photo] = line
    return (np.array(ids, dtype=str), np.array(centre, dtype=float).reshape(-1, 3),
            np.column_stack([omega, phi, kappa]), np.array(numbers, dtype=np.int64))


def _fixed(value: float, width: int, decimals: int, what: str) -> str:
    text = f"{value:{width}.{decimals}f}"
    if len(text) > width:
        raise InputError(f"{what} = {value!r} does not fit the PAT-B field F{width}.{decimals}")
    return text


def orientations_text(photo_ids, position, opk_rad, matrix: str = "object_from_image") -> str:
    """A .ori file in the fixed formats of the module docstring."""
    m = rotation_matrix(opk_rad[:, 0], opk_rad[:, 1], opk_rad[:, 2]).reshape(-1, 3, 3)
    a = _matrix_to_m(m, matrix)  # the transpose is its own inverse
    out = []
    for photo, x, elements in zip(np.asarray(photo_ids, dtype=str).tolist(), np.asarray(position, float),
                                  a.reshape(-1, 9)):
        if len(photo) > 16 or not photo or any(c.isspace() for c in photo):
            raise InputError(f"a photo id must fit the PAT-B field I16 (16 characters, no blanks), found {photo!r}")
        out.append(f"{photo:>16}{'':16}" + "".join(_fixed(v, 16, 5, f"{c} of photo {photo!r}")
                                                   for v, c in zip(x, ("X0", "Y0", "Z0"))))
        out.append("".join(f"{v:16.12f}" for v in elements[:5]))
        out.append("".join(f"{v:16.12f}" for v in elements[5:]))
    return "\n".join(out) + "\n"
