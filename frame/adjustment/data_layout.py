"""Named fields of a residual kind's per-observation data.

A kind's data is one row of numbers per observation (:class:`.problem.ResidualGroup`); a
:class:`DataLayout` names its fields once, so that the code that fills the rows (numpy) and the
code that reads them (the CasADi residual) cannot disagree about the offsets:

>>> layout = DataLayout([("observed", 2), ("rotation", 9), ("time", 1)])
>>> layout.size
12
>>> rows = layout.pack(n, observed=col_row, rotation=r.reshape(n, 9), time=t)   # (n, 12)
>>> f = layout.fields(data_sx)          # inside the residual: f.observed, f.rotation, f.time
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from ..errors import InputError

__all__ = ["DataLayout"]


class DataLayout:
    """Consecutive named fields ``[(name, size), ...]`` of a data row."""

    def __init__(self, fields):
        self.slices = {}
        offset = 0
        for name, size in fields:
            if name in self.slices:
                raise ValueError(f"DataLayout: field {name!r} twice")
            self.slices[name] = slice(offset, offset + int(size))
            offset += int(size)
        self.size = offset

    def pack(self, n: int, **values) -> np.ndarray:
        """An (n, size) array with every field filled: each value broadcast to (n, field size).

        A scalar or a (size,) value is repeated for every row; a (n,) value fills a field of size 1.
        """
        missing = set(self.slices) - set(values)
        extra = set(values) - set(self.slices)
        if missing or extra:
            raise InputError(f"DataLayout.pack: missing fields {sorted(missing)}, unknown fields {sorted(extra)}")
        out = np.empty((int(n), self.size))
        for name, where in self.slices.items():
            value = np.asarray(values[name], dtype=float)
            width = where.stop - where.start
            if value.ndim == 1 and width == 1 and value.shape[0] == n:
                value = value[:, None]
            elif value.ndim >= 2 and value.shape[0] == n:
                value = value.reshape(int(n), -1)  # e.g. (n, 3, 3) rotations, row-major
            try:
                out[:, where] = np.broadcast_to(value, (int(n), width))
            except ValueError:
                raise InputError(f"DataLayout.pack: field {name!r} expects {width} value(s) per row, found shape "
                                 f"{np.shape(values[name])} for {n} rows") from None
        return out

    def fields(self, data) -> SimpleNamespace:
        """The fields of a data column (CasADi SX, or a 1-D numpy row) by name."""
        return SimpleNamespace(**{name: data[where.start:where.stop] for name, where in self.slices.items()})

    def column(self, rows: np.ndarray, name: str) -> np.ndarray:
        """Field ``name`` of packed rows (n, size), shape (n, field size)."""
        return rows[:, self.slices[name]]
