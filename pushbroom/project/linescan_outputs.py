"""The result files of ``pushbroom adjust`` for pushbroom blocks (docs/project-format.md, "Output").

Same files and units as for frame blocks (:mod:`.outputs`): ``report.json`` with exactly the keys
of docs/project-format.md, ``report.txt``, ``images.csv`` (frame images of a mixed block; header only
otherwise), ``trajectory.csv`` (the adjusted EO of every strip at its input sample times with
posterior sigmas, degrees for angles), ``points.csv``, ``residuals.csv`` (line images and frame
images; v_row of a line image is in rows, i.e. along-track pixels) and ``cameras.toml`` (the line
sensors with the estimated boresight in degrees and its sigma, the adjusted focal length and line
calibrations with posterior sigmas for sensors with self-calibration, and any frame cameras).
Sensors with self-calibration add the extension key ``self_calibration`` to ``report.json`` and its
table to ``report.txt`` (:func:`frame.self_calibration.analysis.self_calibration_analysis`, the
same analysis and layout as for frame cameras).  With a ``crs`` other than ``"local"``, positions,
attitudes and points are written back in the user's CRS (attitudes relative to the map's axes at
each sample, docs/geodesy.md).
"""

from __future__ import annotations

import io
import json

import numpy as np

from ..geodesy.block_frame import coordinate_format, eo_to_user
from ..linescan.calibration import LINE_PARAMETERS, file_units_factor
from .csv_format import csv_text
from .outputs import (
    EO_HEADER,
    block_report,
    blunders_text,
    camera_toml_table,
    excluded_points_text,
    frame_images_csv,
    ground_differences_text,
    image_point_w,
    points_csv,
    self_calibration_text,
    summary_text,
    toml_number,
)
from .gnss_imu_outputs import gnss_imu_files, gnss_imu_text
from .satellite_outputs import satellite_files, satellite_text, with_satellite_rows
from .toml_file import toml_text

__all__ = ["linescan_report_dict", "linescan_result_files"]

def _g(value) -> float:
    """A value of cameras.toml with 8 significant digits (calibration values are micrometres in mm)."""
    return float(f"{float(value):.8g}") if np.isfinite(value) else float("nan")


def _image_groups(result):
    names = [g.name for g in result.bundle.problem.residual_groups]
    return [result.bundle.problem.residual_groups[names.index(n)] for n in ("linescan_image_points", "image_points")
            if n in names]


def blunder_list(result) -> list:
    out = list(result.blunders)
    if result.robust_weights is not None:
        group = result.bundle.problem.group("linescan_image_points")
        low = np.flatnonzero((result.robust_weights < 0.1) & group.active)
        # Standardised residuals (residual / sigma, both in mm of the focal plane).
        lin_residual = np.stack([-result.residuals_px[:, 1] * result.bundle.line_obs["rate_mm_per_row"],
                                 result.residuals_px[:, 0] * result.bundle.line_obs["pixel"]], axis=1)
        magnitude = np.sqrt(np.mean((lin_residual / group.sigma) ** 2, axis=1))
        for i in low[np.argsort(-magnitude[low])]:
            out.append({"point": str(group.labels["point"][i]), "image": str(group.labels["image"][i]),
                        "w": float(magnitude[i])})
    return out


def linescan_report_dict(result) -> dict:
    """``report.json`` of a pushbroom block: its line images, frame images and satellite images."""
    block = result.bundle.block
    frame_images = len(block.frame.images) if block.frame is not None else 0
    return block_report(result, images=len(block.images) + frame_images,
                        image_observations=sum(int(g.active.sum()) for g in _image_groups(result)),
                        blunders=blunder_list(result))


def trajectory_csv(result) -> str:
    """Adjusted EO at the input sample times, in the user's CRS (map attitudes; see geodesy.md)."""
    block = result.bundle.block
    parts = [[] for _ in range(14)]
    for traj in result.trajectories:
        n = len(traj["times"])
        position, opk_rad = eo_to_user(block, traj["position"], traj["opk_rad"])
        values = [np.full(n, str(traj["strip"])), np.asarray(traj["times"], dtype=float), *position.T,
                  *np.degrees(opk_rad).T, *traj["sigma"][:, 0:3].T, *np.degrees(traj["sigma"][:, 3:6]).T]
        for part, v in zip(parts, values):
            part.append(v)
    columns = [np.concatenate(p) if p else np.zeros(0) for p in parts]
    xy = coordinate_format(block)
    formats = ["s", "%.6f", xy, xy, "%.4f"] + ["%.8f"] * 3 + ["%.4f"] * 3 + ["%.6f"] * 3
    return csv_text(["strip", "time"] + EO_HEADER, columns, formats)


def residuals_csv(result) -> str:
    groups = _image_groups(result)
    v = [np.where(result.observation_active[:, None], result.residuals_px, np.nan)]
    if result.frame_residuals_px is not None:
        v.append(np.where(groups[1].active[:, None], result.frame_residuals_px, np.nan))
    v = np.vstack(v)
    cols = [np.concatenate([np.asarray(g.labels["point"], dtype=str) for g in groups]),
            np.concatenate([np.asarray(g.labels["image"], dtype=str) for g in groups]), v[:, 0], v[:, 1]]
    header, formats = ["point", "image", "v_col", "v_row"], ["s", "s", "%.4f", "%.4f"]
    if result.snooping and result.w is not None:
        w = image_point_w(result)
        extra = len(v) - len(w)
        cols += [np.concatenate([np.where(result.observation_active, w, np.nan), np.full(extra, np.nan)]),
                 np.concatenate([result.redundancy_numbers.mean(axis=1), np.full(extra, np.nan)])]
        header += ["w", "redundancy"]
        formats += ["%.3f", "%.4f"]
    return csv_text(header, with_satellite_rows(result, header, cols), formats)


def cameras_toml(result) -> str:
    """``cameras.toml``: the line sensors (boresight, adjusted focal length and line calibrations with
    posterior sigmas) and the frame cameras of a mixed block."""
    b = result.bundle
    sensors = []
    for i, sensor_id in enumerate(b.sensor_ids):
        sensor = b.block.sensors[sensor_id]
        focal, focal_sigma = result.focal_length.get(sensor_id, (sensor.focal_length_mm, 0.0))
        table = {"id": sensor_id, "type": "linescan", "focal_length": toml_number(focal),
                 "pixel_size": sensor.pixel_size_mm, "detectors": sensor.detectors, "line_period": sensor.line_period_s}
        if sensor.self_calibration:
            table.update(calibration=True, focal_length_sigma=_g(focal_sigma))
        if result.boresight_rad is not None:
            table["boresight"] = [toml_number(a, 8) for a in np.degrees(result.boresight_rad[i])]
            table["boresight_sigma"] = [toml_number(v) for v in np.degrees(result.boresight_sigma_rad[i])]
        factor = file_units_factor()
        table["lines"] = []
        for line in sensor.lines.values():
            entry = {"id": line.id, "x": toml_number(line.x_mm), "y_offset": toml_number(line.y_offset_mm)}
            calibration, sigma = result.line_calibration.get((sensor_id, line.id), (line.calibration, None))
            values = calibration.to_file_units()
            if sensor.self_calibration or any(values.values()):
                entry["calibration_values"] = {n: _g(v) for n, v in values.items()}
            if sensor.self_calibration and sigma is not None:
                entry["calibration_sigma"] = {n: _g(v) for n, v in zip(LINE_PARAMETERS, sigma * factor)}
            table["lines"].append(entry)
        sensors.append(table)
    frame = b.block.frame
    cameras = [] if frame is None else [
        camera_toml_table(camera_id, frame.cameras[camera_id], result.interior[i], result.interior_sigma[i])
        for i, camera_id in enumerate(frame.cameras)]
    return toml_text({"sensors": sensors, "cameras": cameras or None},
                     "line sensors with the estimated boresight (deg, dM on the left of M); sigmas 0 where fixed\n"
                     "line calibration values and sigmas: mm, scale ppm, rotation deg (docs/linescan.md)")


def report_text(result, report) -> str:
    out = io.StringIO()
    b = result.bundle
    model = b.model
    out.write(f"Block adjustment: {b.block.name}\n")
    out.write(f"  trajectory model: {' '.join(str(k) for k in model.key)} ({len(b.block.strips)} strips)\n")
    out.write(summary_text(result.summary, report))
    out.write(excluded_points_text(result))
    out.write(ground_differences_text(report))
    out.write(satellite_text(result))
    out.write(gnss_imu_text(result))
    if result.boresight_rad is not None:
        out.write("\n  Boresight misalignment (deg, omega phi kappa)\n")
        for i, sensor_id in enumerate(b.sensor_ids):
            a = np.degrees(result.boresight_rad[i])
            sg = np.degrees(result.boresight_sigma_rad[i])
            out.write(f"  {sensor_id}: " + "  ".join(f"{x:+.5f} +- {y:.5f}" for x, y in zip(a, sg)) + "\n")
    for analysis in result.self_calibration:
        focal, focal_sigma = result.focal_length[analysis["sensor"]]
        out.write(f"\n  Sensor {analysis['sensor']}: adjusted focal length {focal:.5f} +- {focal_sigma:.5f} mm "
                  "(focal_length below: the correction of the given one)")
        out.write(self_calibration_text(analysis))
    out.write(blunders_text(report))
    return out.getvalue()


def linescan_result_files(result) -> dict:
    """Every output file of docs/project-format.md, by name, as text."""
    report = linescan_report_dict(result)
    return {
        "report.json": json.dumps(report, indent=2) + "\n",
        "report.txt": report_text(result, report),
        "images.csv": frame_images_csv(result.bundle.block.frame, result),
        "trajectory.csv": trajectory_csv(result),
        "points.csv": points_csv(result),
        "residuals.csv": residuals_csv(result),
        "cameras.toml": cameras_toml(result),
        **satellite_files(result),
        **gnss_imu_files(result),
    }
