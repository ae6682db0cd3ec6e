"""The comparison as the ISPRS 1980 paper's tables (text) and as CSV.

Per model and number of control points: RMSE and AVMR (absolute value of the maximum residual)
per axis, for the control and for the check points, in metres (X, Y, Z) and in pixels (col,
row).  With random control sets (``--repeat N``) a table cell aggregates the N draws: the RMSE
is the quadratic mean of the draws' RMSEs (the RMSE over all draws' points when every draw
evaluates the same points), the AVMR the maximum over the draws.  The CSV holds every draw.

A fit without redundancy shows ``exact`` in its control cells (its residuals are 0 by
construction); a row whose fits were all unusable (fit reports worse than the comparison's
threshold) or that has no number at all says so instead of a row of '-'.
"""

from __future__ import annotations

import io
import math

import numpy as np

from .evaluation import GROUND_AXES, PIXEL_AXES
from .frame_engine import Comparison

__all__ = ["aggregate", "row_status", "text_report", "runs_csv", "CSV_COLUMNS", "ROW_TEXT"]


def _columns():
    out = ["model", "control_count", "repeat", "images_fitted", "images", "check_points_evaluated", "check_points"]
    for unit, axes in (("m", GROUND_AXES), ("px", PIXEL_AXES)):
        for which in ("control", "check"):
            for stat in ("rmse", "max"):
                out += [f"{which}_{stat}_{a}_{unit}" for a in axes]
    return out + ["status", "seconds", "control_points", "note"]


#: Columns of ``compare.csv``, one row per model, control count and draw.
CSV_COLUMNS = _columns()


def _value(table, stat, axis):
    if table is None:
        return math.nan
    key = "rmse" if stat == "rmse" else "max_abs"
    return float(table[key].get(axis, math.nan))


def _run_values(run):
    values = {}
    for unit, source, axes in (("m", run.ground, GROUND_AXES), ("px", run.pixels, PIXEL_AXES)):
        for which in ("control", "check"):
            for stat in ("rmse", "max"):
                for a in axes:
                    values[f"{which}_{stat}_{a}_{unit}"] = _value(source.get(which), stat, a)
    return values


def aggregate(comparison: Comparison) -> list:
    """One dict per (model, control count) in run order: the table cells and the notes."""
    groups = {}
    for run in comparison.runs:
        groups.setdefault((run.model, run.control_count), []).append(run)
    rows = []
    for (model, count), runs in groups.items():
        values = [_run_values(r) for r in runs]
        row = {"model": model, "control_count": count, "draws": len(runs)}
        for key in values[0]:
            column = np.array([v[key] for v in values], dtype=float)
            known = column[~np.isnan(column)]  # draws without a value are left out; an infinite one is kept
            if len(known) == 0:
                row[key] = math.nan
            elif "_rmse_" in key:
                row[key] = float(np.sqrt(np.mean(known**2)))
            else:
                row[key] = float(np.max(known))
        row["images_fitted"] = min(r.counts["images_fitted"] for r in runs)
        row["images"] = runs[0].counts["images"]
        row["check_points_evaluated"] = min(r.counts["check_points_evaluated"] for r in runs)
        row["check_points"] = runs[0].counts["check_points"]
        row["notes"] = sorted({r.note for r in runs if r.note})
        row["status"] = row_status([r.status for r in runs])
        rows.append(row)
    return rows


def row_status(statuses) -> str:
    """The status of a table row of draws: ``ok`` when one draw is, else ``exact`` when one draw
    is (the control cells of exact draws are left out of the others' aggregation), else
    ``unusable`` or ``not_evaluated``."""
    for status in ("ok", "exact", "unusable"):
        if status in statuses:
            return status
    return "not_evaluated"


#: What a row without numbers says instead (the notes give the reasons).
ROW_TEXT = {"unusable": "unusable: no image's fit is usable (see the notes); left out",
            "not_evaluated": "not evaluated (see the notes)"}


def _fmt(value, width=8):
    if value is None or np.isnan(value):
        return "-".rjust(width)
    if not np.isfinite(value):  # an overflow: say so rather than hide it behind '-'
        return ("inf" if value > 0 else "-inf").rjust(width)
    if abs(value) >= 100:
        return f"{value:{width}.1f}"
    return f"{value:{width}.3f}"


def _table(rows, unit, axes, title):
    label = {"x": "X", "y": "Y", "z": "Z", "col": "col", "row": "row"}
    head_axes = "".join(f"{label[a] + ' (' + unit + ')':>9}" for a in axes)
    groups = ["RMSE of control", "AVMR of control", "RMSE of check", "AVMR of check"]
    width = 9 * len(axes)
    lines = [title, "-" * len(title)]
    lines.append(f"{'model':<10}{'control':>8}{'images':>9}{'checks':>8} " + " ".join(f"{g:^{width}}" for g in groups))
    lines.append(f"{'':<10}{'points':>8}{'fitted':>9}{'used':>8} " + " ".join(head_axes for _ in groups))
    for row in rows:
        head = (f"{row['model']:<10}{row['control_count']:>8}{row['images_fitted']:>5}/{row['images']:<3}"
                f"{row['check_points_evaluated']:>4}/{row['check_points']:<3} ")
        if row["status"] in ROW_TEXT:
            lines.append(head + " " + ROW_TEXT[row["status"]])
            continue
        cells = []
        for which in ("control", "check"):
            for stat in ("rmse", "max"):
                if which == "control" and row["status"] == "exact":
                    cells.append("".join(" " + "exact".rjust(8) for _ in axes))
                    continue
                cells.append("".join(" " + _fmt(row[f"{which}_{stat}_{a}_{unit}"]) for a in axes))
        lines.append(head + " ".join(cells))
    return lines


def text_report(comparison: Comparison) -> str:
    """The tables for a person: ground (m) and image (px), then the notes."""
    rows = aggregate(comparison)
    how = comparison.selection + (f", {comparison.repeat} draws per count" if comparison.repeat else "")
    lines = [f"Comparison of models: {comparison.project_name} (control: {how})", ""]
    lines += _table(rows, "m", GROUND_AXES, "Ground coordinates, estimated - given (m)")
    lines.append("")
    lines += _table(rows, "px", PIXEL_AXES, "Image coordinates, predicted - measured (px)")
    notes = [(r["model"], r["control_count"], n) for r in rows for n in r["notes"]]
    general = list(getattr(comparison, "notes", []) or [])
    if notes or general:
        lines += ["", "Notes"]
        lines += [f"  {n}" for n in general]
        lines += [f"  {m}, {c} control points: {n}" for m, c, n in notes]
    lines += ["", "RMSE = sqrt(mean e^2), AVMR = max |e| per axis; '-' = not available (see the notes; "
              "the 2D polynomial has no Z); 'inf' = too large for a number; 'exact' = fitted without redundancy "
              "(as many unknowns as observations): its control residuals are 0 by construction, not a result."]
    return "\n".join(lines) + "\n"


def runs_csv(comparison: Comparison) -> str:
    """Every run as a CSV row (columns :data:`CSV_COLUMNS`), numbers with 6 decimals, NaN empty, an
    overflow ``inf``; ``status`` that of :attr:`pushbroom.compare.frame_engine.RunResult.status`
    (the control cells of an ``exact`` run are empty)."""
    out = io.StringIO()
    out.write(",".join(CSV_COLUMNS) + "\n")
    for run in comparison.runs:
        values = _run_values(run)
        cells = [run.model, str(run.control_count), str(run.repeat), str(run.counts["images_fitted"]),
                 str(run.counts["images"]), str(run.counts["check_points_evaluated"]), str(run.counts["check_points"])]
        for key in CSV_COLUMNS[7:-4]:
            v = values[key]
            cells.append("" if np.isnan(v) else f"{v:.6f}" if np.isfinite(v) else ("inf" if v > 0 else "-inf"))
        note = run.note.replace('"', "'")
        cells += [run.status, f"{run.seconds:.3f}", ";".join(run.control_ids), f'"{note}"' if note else ""]
        out.write(",".join(cells) + "\n")
    return out.getvalue()
