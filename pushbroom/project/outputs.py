"""The result files of ``pushbroom adjust`` (docs/project-format.md, "Output"), as text, ready to write atomically.

Units follow the input files: metres, degrees for angles (sigmas too), pixels for image
residuals.  ``report.json`` holds the keys of docs/project-format.md plus, for cameras with additional
parameters, the extension key ``self_calibration`` (the analysis of
:mod:`frame.self_calibration.analysis`); everything else a person wants (timings, ignored points,
interior orientation, the self-calibration table) goes to ``report.txt``.
"""

from __future__ import annotations

import io
import json

import numpy as np

from frame.bundle import BundleResult

from ..geodesy.block_frame import coordinate_format, eo_to_user, points_to_user
from .csv_format import csv_text
from .gnss_imu_outputs import gnss_imu_files, gnss_imu_report, gnss_imu_text
from .satellite_outputs import satellite_counts, satellite_files, satellite_report, satellite_text, with_satellite_rows
from .toml_file import toml_text

__all__ = ["report_dict", "result_files", "block_report", "json_number", "difference_table_json", "self_calibration_json",
           "EO_HEADER", "frame_images_csv", "points_csv", "image_point_w", "camera_toml_table",
           "toml_number"]

#: The EO columns of images.csv and trajectory.csv (after ``image,camera`` or ``strip,time``).
EO_HEADER = ["x", "y", "z", "omega", "phi", "kappa", "sigma_x", "sigma_y", "sigma_z", "sigma_omega", "sigma_phi",
             "sigma_kappa"]


def json_number(value, digits: int = 6):
    """A number of report.json: rounded to ``digits`` decimals, None (null) where it is not finite."""
    value = float(value)
    return None if not np.isfinite(value) else round(value, digits)


def difference_table_json(table) -> dict | None:
    """A table of :func:`frame.adjustment.accuracy.difference_table` as report.json writes it
    (``rmse`` and ``max_abs`` per axis, 6 decimals), None for no table."""
    if table is None:
        return None
    return {"rmse": {a: json_number(v) for a, v in table["rmse"].items()},
            "max_abs": {a: json_number(v) for a, v in table["max_abs"].items()}}


def report_dict(result: BundleResult) -> dict:
    """``report.json`` of docs/project-format.md for a frame block (with any satellite images)."""
    block = result.bundle.block
    return block_report(result, images=len(block.images), image_observations=int(np.sum(result.observation_active)),
                        blunders=blunder_list(result))


def block_report(result, *, images: int, image_observations: int, blunders: list) -> dict:
    """``report.json`` of docs/project-format.md of any block (all keys required; ground figures m,
    image figures px).

    ``images`` and ``image_observations`` count the block's own images and active image
    observations (frame images, line images); the satellite images of the result are added here.
    ``blunders``: dicts ``point``, ``image``, ``w``.  Extension keys ``self_calibration``,
    ``excluded_points``, ``satellite`` and ``gnss_imu`` when there is something to say.
    """
    bundle = result.bundle
    satellite_images, satellite_observations = satellite_counts(result)
    excluded = excluded_points(result)
    return {
        "format": 1,
        "converged": bool(result.converged),
        "iterations": int(result.iterations),
        "seconds": json_number(result.seconds, 3),
        "sigma0": json_number(result.sigma0, 4),
        "redundancy": int(result.redundancy),
        "counts": {
            "images": int(images) + satellite_images,
            "points": int(len(bundle.point_ids) - len(result.dropped_points)),
            "image_observations": int(image_observations) + satellite_observations,
            "control_points": int(len(bundle.control_index)),
            "check_points": int(len(bundle.check_index)),
        },
        "image_residuals": {k: json_number(v, 4) for k, v in result.image_residuals.items()},
        "control": difference_table_json(result.control),
        "check": difference_table_json(result.check),
        "blunders": [{"point": b["point"], "image": b["image"], "w": json_number(b["w"], 2)} for b in blunders],
        **({"self_calibration": self_calibration_json(result)} if result.self_calibration else {}),
        **({"excluded_points": excluded} if excluded else {}),
        **satellite_report(result),
        **gnss_imu_report(result),
    }


#: Why a point of the input is not in the adjustment (:func:`frame.components.assemble`).
IGNORED_REASON = "seen in fewer than two images and without control coordinates for X, Y and Z"


def excluded_points(result) -> list:
    """Every point left out of the adjustment, as dicts ``point``, ``reason``: the points of the
    input that could not be used, then those data snooping dropped (extension key
    ``excluded_points`` of report.json, present when there are any)."""
    return ([{"point": str(p), "reason": IGNORED_REASON} for p in result.bundle.ignored_points]
            + [dict(d) for d in getattr(result, "dropped_points", [])])


def excluded_points_text(result) -> str:
    """The points left out of the adjustment and why (report.txt), at most 20 listed."""
    excluded = excluded_points(result)
    if not excluded:
        return ""
    lines = [f"  excluded from the adjustment: {len(excluded)} point(s)"]
    lines += [f"    {item['point']}: {item['reason']}" for item in excluded[:20]]
    if len(excluded) > 20:
        lines.append(f"    ... and {len(excluded) - 20} more (report.json, key excluded_points)")
    return "\n".join(lines) + "\n"


def adjusted_point_rows(result) -> np.ndarray:
    """Indices of the points with adjusted coordinates (those data snooping dropped are left out)."""
    dropped = [d["point"] for d in getattr(result, "dropped_points", [])]
    point_ids = np.asarray(result.bundle.point_ids, dtype=str)
    return np.flatnonzero(~np.isin(point_ids, np.asarray(dropped, dtype=str))).astype(np.int64)


def self_calibration_json(result) -> list:
    """Extension key ``self_calibration``: per camera the set, each parameter's estimate, sigma and
    t-value, the correlations above 0.9 and the parameters that are not significant."""
    out = []
    for item in result.self_calibration:
        entry = dict(item)
        entry["parameters"] = [
            {**p, "value": float(p["value"]), "sigma": p["sigma"], "t": None if p["t"] is None else round(p["t"], 3)}
            for p in item["parameters"]
        ]
        entry["correlations"] = [{**c, "r": round(c["r"], 4)} for c in item["correlations"]]
        entry["critical_t"] = round(item["critical_t"], 4)
        out.append(entry)
    return out


def blunder_list(result: BundleResult) -> list:
    """Blunders: removed by data snooping, or (robust option) left with a weight below 0.1.

    For robust estimation ``w`` is Baarda's statistic when covariances were computed, otherwise
    the standardised residual.
    """
    out = list(result.blunders)
    if result.robust_weights is not None:
        group = result.bundle.problem.group("image_points")
        low = np.flatnonzero((result.robust_weights < 0.1) & group.active)
        if result.w is not None:
            # fmax ignores nan like nanmax, but without warning on the rows of observations
            # removed by snooping (w = nan for both coordinates).
            magnitude = np.fmax.reduce(np.abs(result.w), axis=1)
        else:
            magnitude = np.sqrt(np.mean((result.residuals_px / (group.sigma / _pixel(result)[:, None])) ** 2, axis=1))
        for i in low[np.argsort(-magnitude[low])]:
            out.append({"point": str(group.labels["point"][i]), "image": str(group.labels["image"][i]), "w": float(magnitude[i])})
    return out


def _pixel(result):
    group = result.bundle.problem.group("image_points")
    return np.array([c.pixel_size_mm for c in result.bundle.cameras])[group.indices[1]]


def frame_images_csv(frame_block, result) -> str:
    """``images.csv``: the adjusted EO of the frame images of ``frame_block`` (None: none, header
    only) with posterior sigmas, in the user's CRS, angles and their sigmas in degrees."""
    if frame_block is None:
        return "image,camera," + ",".join(EO_HEADER) + "\n"
    deg = np.degrees
    position, opk_rad = eo_to_user(frame_block, result.eo_position, result.eo_opk_rad)
    cols = [
        np.asarray(frame_block.images.ids, dtype=str), np.asarray(frame_block.images.camera_ids, dtype=str),
        *position.T, *deg(opk_rad).T, *result.eo_sigma[:, 0:3].T, *deg(result.eo_sigma[:, 3:6]).T,
    ]
    xy = coordinate_format(frame_block)
    formats = ["s", "s", xy, xy, "%.4f"] + ["%.8f"] * 3 + ["%.4f"] * 3 + ["%.6f"] * 3
    return csv_text(["image", "camera"] + EO_HEADER, cols, formats)


def points_csv(result) -> str:
    """``points.csv``: the adjusted points (those data snooping dropped left out) with posterior
    sigmas (m) and their role, in the user's CRS."""
    b = result.bundle
    rows = adjusted_point_rows(result)
    xyz = points_to_user(b.block, result.points_xyz[rows])
    cols = [np.asarray(b.point_ids, dtype=str)[rows], *xyz.T, *result.points_sigma[rows].T,
            np.asarray(b.point_role, dtype=str)[rows]]
    xy = coordinate_format(b.block)
    return csv_text(["point", "x", "y", "z", "sigma_x", "sigma_y", "sigma_z", "role"], cols,
                    ["s", xy, xy] + ["%.4f"] * 4 + ["s"])


def image_point_w(result) -> np.ndarray:
    """One w-test statistic per image point of ``result.w`` (n, 2): that of its coordinate with
    the larger |w| (residuals.csv's ``w``)."""
    return result.w[np.arange(len(result.w)), np.nanargmax(np.abs(np.nan_to_num(result.w, nan=0.0)), axis=1)]


def residuals_csv(result: BundleResult) -> str:
    """Residuals of every image observation: frame images, then satellite images."""
    names = [g.name for g in result.bundle.problem.residual_groups]
    header = ["point", "image", "v_col", "v_row"]
    formats = ["s", "s", "%.4f", "%.4f"]
    snooping = result.snooping and (result.w is not None or "image_points" not in names)
    if snooping:
        header += ["w", "redundancy"]
        formats += ["%.3f", "%.4f"]
    if result.robust_weights is not None:
        header.append("weight")
        formats.append("%.4f")
    cols = [np.zeros(0) for _ in header]
    if "image_points" in names:
        group = result.bundle.problem.group("image_points")
        v = np.where(result.observation_active[:, None], result.residuals_px, np.nan)
        cols = [np.asarray(group.labels["point"], dtype=str), np.asarray(group.labels["image"], dtype=str),
                v[:, 0], v[:, 1]]
        if snooping:
            if result.w is not None and result.redundancy_numbers is not None:
                # One w and one redundancy per image point: its larger |w| component, its mean redundancy.
                w = image_point_w(result)
                cols += [np.where(result.observation_active, w, np.nan), result.redundancy_numbers.mean(axis=1)]
            else:
                cols += [np.full(len(v), np.nan), np.full(len(v), np.nan)]
        if result.robust_weights is not None:
            cols.append(np.asarray(result.robust_weights, dtype=float))
    return csv_text(header, with_satellite_rows(result, header, cols), formats)


def cameras_toml(result: BundleResult) -> str:
    """``cameras.toml``: the adjusted interior orientation of every camera, in the keys of ``project.toml``."""
    tables = []
    for i, camera_id in enumerate(result.bundle.camera_ids):
        spec = result.bundle.block.cameras[camera_id]
        analysis = next((a for a in result.self_calibration if a["camera"] == camera_id), None)
        tables.append(camera_toml_table(camera_id, spec, result.interior[i], result.interior_sigma[i],
                                        spec.self_calibration, analysis))
    return toml_text({"cameras": tables}, "adjusted interior orientation (mm); sigmas 0 where fixed\n"
                                          "self-calibration values in conventional units, see docs/self-calibration.md")


def camera_toml_table(camera_id: str, spec, interior, interior_sigma, self_calibration: str = "none",
                      analysis: dict | None = None) -> dict:
    """One ``[[cameras]]`` table of ``cameras.toml``.

    ``interior`` and ``interior_sigma`` are (focal_length, x0, y0) and their posterior sigmas in mm
    (written to 6 decimals, ``nan`` where undetermined); ``analysis`` (the self-calibration analysis
    of the camera, or None) adds the set's degree, its adjusted values and posterior sigmas.
    """
    f, x0, y0 = (toml_number(v) for v in interior)
    sf, sx0, sy0 = (toml_number(v) for v in interior_sigma)
    table = {"id": camera_id, "type": "frame", "focal_length": f, "focal_length_sigma": sf,
             "principal_point": [x0, y0], "principal_point_sigma": [sx0, sy0], "pixel_size": spec.pixel_size_mm,
             "width": spec.width, "height": spec.height, "self_calibration": self_calibration}
    if analysis is not None:
        table["self_calibration_degree"] = analysis["degree"]  # None (no degree) is left out
        table["self_calibration_values"] = {p["name"]: float(p["value"]) for p in analysis["parameters"]}
        table["self_calibration_sigma"] = {p["name"]: float("nan") if p["sigma"] is None else float(p["sigma"])
                                           for p in analysis["parameters"]}
    return table


def toml_number(value, decimals: int = 6) -> float:
    """A value of cameras.toml: 6 decimals (far below any sigma in mm), ``nan`` where undetermined."""
    return round(float(value), decimals) if np.isfinite(value) else float("nan")


#: What a report for a person writes for a value report.json holds as null.
NOT_AVAILABLE = "n/a"


def text_number(value, spec: str = "") -> str:
    """A number of report.txt: ``format(value, spec)`` when it is finite; ``inf``, ``-inf`` and
    ``nan`` as such; :data:`NOT_AVAILABLE` for None (a value that report.json holds as null
    because it is not a finite number)."""
    if value is None:
        return NOT_AVAILABLE
    if isinstance(value, (int, np.integer)):
        return format(int(value), spec)
    value = float(value)
    if np.isnan(value):
        return "nan"
    if np.isinf(value):
        return "inf" if value > 0 else "-inf"
    return format(value, spec)


def _table_cell(value, width: int = 10) -> str:
    """A cell of a fixed-width table: 4 decimals, or 3 significant digits and an exponent for a
    value too large for the column (a coordinate of 1e308 must not break the layout)."""
    if value is not None and np.isfinite(float(value)) and abs(float(value)) >= 10 ** (width - 6):
        return f"{float(value):{width}.2e}"
    return text_number(value, ".4f").rjust(width)


def summary_text(summary, report: dict) -> str:
    """Convergence, time split, sigma0, counts and image residuals: the head of every report.txt."""
    c = report["counts"]
    s = summary.seconds
    return (
        f"  converged: {report['converged']} ({summary.message}) after {report['iterations']} iterations, "
        f"{report['seconds']} s\n"
        f"  time split: jacobian {s['jacobian']:.3f} s, normal equations {s['normal_equations']:.3f} s, "
        f"linear solve {s['linear_solve']:.3f} s\n"
        f"  sigma0 = {text_number(report['sigma0'])}  redundancy = {report['redundancy']}\n"
        f"  images {c['images']}, points {c['points']}, image observations {c['image_observations']}, "
        f"control points {c['control_points']}, check points {c['check_points']}\n"
        f"  image residuals: RMSE {text_number(report['image_residuals']['rmse_px'])} px, "
        f"max {text_number(report['image_residuals']['max_px'])} px\n"
    )


def ground_differences_text(report: dict) -> str:
    """The ISPRS 1980 table: RMSE and AVMR per axis at control and check points (m)."""
    lines = ["", "  Differences at ground points (m)",
             f"  {'':10s}{'RMSE X':>10s}{'RMSE Y':>10s}{'RMSE Z':>10s}{'AVMR X':>10s}{'AVMR Y':>10s}{'AVMR Z':>10s}"]
    missing = False
    for name in ("control", "check"):
        t = report[name]
        if t is None:
            lines.append(f"  {name:10s}{'(none)':>10s}")
            continue
        values = [t["rmse"][a] for a in "xyz"] + [t["max_abs"][a] for a in "xyz"]
        missing |= any(v is None for v in values)
        lines.append(f"  {name:10s}" + "".join(_table_cell(v) for v in values))
    if missing:
        lines.append(f"  {NOT_AVAILABLE}: not a finite number (an overflow: check the given coordinates); null in "
                     "report.json")
    return "\n".join(lines) + "\n"


def blunders_text(report: dict) -> str:
    """The observations data snooping removed, with their w-test statistics."""
    blunders = report["blunders"]
    lines = ["", f"  Blunders: {len(blunders)}"]
    lines += [f"    point {item['point']} in image {item['image']}: w = {text_number(item['w'])}" for item in blunders]
    return "\n".join(lines) + "\n"


def report_text(result: BundleResult, report: dict) -> str:
    """The report for a person: summary, and the ISPRS 1980 tables of RMSE and AVMR."""
    out = io.StringIO()
    b = result.bundle
    out.write(f"Block adjustment: {b.block.name}\n")
    out.write(summary_text(result.summary, report))
    out.write(excluded_points_text(result))
    out.write(ground_differences_text(report))
    out.write(satellite_text(result))
    out.write(gnss_imu_text(result))
    if b.camera_ids:
        out.write("\n  Interior orientation (mm)\n")
    for i, camera_id in enumerate(b.camera_ids):
        f, x0, y0 = result.interior[i]
        sf, sx0, sy0 = result.interior_sigma[i]
        out.write(f"  {camera_id}: f = {f:.5f} +- {sf:.5f}, x0 = {x0:.5f} +- {sx0:.5f}, y0 = {y0:.5f} +- {sy0:.5f}\n")
    for analysis in result.self_calibration:
        out.write(self_calibration_text(analysis))
    for camera_id, names in b.known_corrections.items():
        out.write(f"\n  Known corrections applied to camera {camera_id}: {', '.join(names)}\n")
    asked = [c for c, spec in b.block.cameras.items() if (spec.earth_curvature or spec.refraction)
             and c not in b.known_corrections]
    if asked:
        out.write(f"\n  Earth curvature / refraction not applied to camera(s) {', '.join(asked)}: the computation "
                  f"frame is Cartesian (crs = {b.block.crs!r}); they apply only to a map projection computed as if "
                  f"Cartesian ([adjustment] object_space = \"map_projection\")\n")
    out.write(blunders_text(report))
    return out.getvalue()


def self_calibration_text(analysis: dict) -> str:
    """The analysis table of one camera's additional parameters (estimate, sigma, t, verdict)."""
    out = io.StringIO()
    degree = f", degree {analysis['degree']}" if analysis["degree"] is not None else ""
    owner = f"sensor {analysis['sensor']}" if "sensor" in analysis else f"camera {analysis['camera']}"
    out.write(f"\n  Self-calibration of {owner}: set {analysis['set']}{degree} "
              f"(|t| > {analysis['critical_t']:.3f} is significant at 95 %)\n")
    out.write(f"  {'parameter':14s}{'unit':>7s}{'estimate':>14s}{'sigma':>12s}{'t':>9s}  status\n")
    for p in analysis["parameters"]:
        sigma = "" if p["sigma"] is None else f"{p['sigma']:.4e}"
        t = "" if p["t"] is None else f"{p['t']:.2f}"
        verdict = p["status"] + ("" if p["significant"] is None else ", significant" if p["significant"]
                                 else ", NOT significant")
        out.write(f"  {p['name']:14s}{p['unit']:>7s}{p['value']:>14.4e}{sigma:>12s}{t:>9s}  {verdict}\n")
    if analysis["correlations"]:
        out.write("  correlations |r| > 0.9 (flagged):\n")
        for c in analysis["correlations"]:
            out.write(f"    {c['a']} ~ {c['b']}: r = {c['r']:+.3f}\n")
    else:
        out.write("  no correlation |r| > 0.9 with other parameters or the orientation\n")
    if analysis["not_significant"]:
        out.write(f"  recommendation: not significant, fix (remove from free): {', '.join(analysis['not_significant'])}\n")
    else:
        out.write("  recommendation: every estimated parameter is significant\n")
    return out.getvalue()


def result_files(result: BundleResult) -> dict:
    """Every output file of docs/project-format.md, by name, as text."""
    report = report_dict(result)
    return {
        "report.json": json.dumps(report, indent=2) + "\n",
        "report.txt": report_text(result, report),
        "images.csv": frame_images_csv(result.bundle.block, result),
        # No pushbroom strips in a frame block: the trajectory table has its header only.
        "trajectory.csv": "strip,time," + ",".join(EO_HEADER) + "\n",
        "points.csv": points_csv(result),
        "residuals.csv": residuals_csv(result),
        "cameras.toml": cameras_toml(result),
        **satellite_files(result),
        **gnss_imu_files(result),
    }
