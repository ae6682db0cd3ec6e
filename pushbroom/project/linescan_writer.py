"""Write a pushbroom block as a project folder (docs/project-format.md): the inverse of :mod:`.linescan_reader`.

Used by the simulator (``pushbroom simulate ads``).  ``project.toml`` is written through
``tomli_w`` (every value with all its digits); CSV precision: metres ``%.6f``, degrees ``%.10f``,
seconds ``%.6f`` (time0 ``%.9f``), pixels ``%.4f``: far below any noise.
Frame parts of a mixed block are not written here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from frame.errors import InputError

from ..linescan.calibration import LINE_PARAMETERS, file_units_factor
from .toml_file import toml_text

__all__ = ["write_linescan_project", "linescan_toml"]


def _sigma(x) -> str:
    return "" if not np.isfinite(x) else repr(float(x))


def linescan_toml(block) -> str:
    """``project.toml`` of a pushbroom block: settings, ``[trajectory]`` and the ``[[sensors]]``."""
    t, s = block.trajectory, block.settings
    document = {
        "format": 1, "name": block.name, "crs": block.crs,
        "defaults": {"image_sigma": float(block.default_image_sigma_px)},
        "adjustment": {"max_iterations": int(s.max_iterations), "robust": s.robust, "snooping": bool(s.snooping)},
        "trajectory": {"model": t.model, "degree": int(t.degree), "position_degree": int(t.position_degree),
                       "attitude_degree": int(t.attitude_degree), "boresight": bool(t.boresight),
                       "fix_interval": float(t.fix_interval), "interpolation_order": int(t.interpolation_degree)},
        "sensors": [_sensor_table(sensor) for sensor in block.sensors.values()],
    }
    return toml_text(document, "Pushbroom block (docs/project-format.md version 1)")


def _sensor_table(sensor) -> dict:
    """One ``[[sensors]]`` table with its lines and calibration keys (file units).

    Free parameters go to ``free``, weighted ones (> 0) to the sigma tables, fixed ones nowhere;
    values only where not zero.
    """
    table = {"id": sensor.id, "type": "linescan", "focal_length": float(sensor.focal_length_mm),
             "pixel_size": float(sensor.pixel_size_mm), "detectors": int(sensor.detectors),
             "line_period": float(sensor.line_period_s), "principal_point": [float(v) for v in sensor.principal_point_mm]}
    if sensor.self_calibration:
        table["calibration"] = True
        if np.isnan(sensor.focal_length_sigma_mm):
            table["free"] = ["focal_length"]
        elif sensor.focal_length_sigma_mm > 0:
            table["focal_length_sigma"] = float(sensor.focal_length_sigma_mm)
    factor = file_units_factor()
    table["lines"] = []
    for line in sensor.lines.values():
        entry = {"id": line.id, "x": float(line.x_mm), "y_offset": float(line.y_offset_mm)}
        sigma = np.asarray(line.calibration_sigma) * factor
        free = [n for n, v in zip(LINE_PARAMETERS, sigma) if np.isnan(v)]
        if sensor.self_calibration and free:
            entry["free"] = free
        values = {n: float(v) for n, v in line.calibration.to_file_units().items() if v != 0}
        if values:
            entry["calibration_values"] = values
        if sensor.self_calibration and np.any(sigma > 0):
            entry["calibration_sigma"] = {n: float(v) for n, v in zip(LINE_PARAMETERS, sigma) if v > 0}
        table["lines"].append(entry)
    return table


def write_linescan_project(block, out_dir) -> Path:
    """Write project.toml, strips.csv, trajectory.csv, image_points.csv, ground_points.csv."""
    if block.frame is not None:
        raise InputError("write_linescan_project: blocks with frame images are not written by this writer")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "project.toml").write_text(linescan_toml(block), encoding="utf-8")
    im = block.images
    rows = ["image,strip,sensor,line,time0,rows\n"] + [
        f"{i},{s},{se},{li},{t0:.9f},{r if r > 0 else ''}\n"
        for i, s, se, li, t0, r in zip(im.ids, im.strip_ids, im.sensor_ids, im.line_ids, im.time0_s, im.rows)]
    (out / "strips.csv").write_text("".join(rows), encoding="utf-8")
    header = "strip,time,x,y,z,omega,phi,kappa,sigma_x,sigma_y,sigma_z,sigma_omega,sigma_phi,sigma_kappa\n"
    with open(out / "trajectory.csv", "w", encoding="utf-8", newline="\n") as fh:
        fh.write(header)
        for strip in block.strips:
            opk = np.degrees(strip.opk_rad)
            sig = strip.sigma.copy()
            sig[:, 3:] = np.degrees(sig[:, 3:])
            fh.write("".join(
                f"{strip.id},{t:.6f},{p[0]:.6f},{p[1]:.6f},{p[2]:.6f},{a[0]:.10f},{a[1]:.10f},{a[2]:.10f},"
                + ",".join(_sigma(v) for v in s) + "\n"
                for t, p, a, s in zip(strip.times_s, strip.positions_m, opk, sig)))
    obs = block.observations
    sig = ["" if not np.isfinite(v) else repr(float(v)) for v in obs.sigma_px]
    (out / "image_points.csv").write_text("point,image,col,row,sigma\n" + "".join(
        f"{p},{i},{c:.4f},{r:.4f},{s}\n" for p, i, (c, r), s in zip(obs.point_ids, obs.image_ids, obs.col_row, sig)),
        encoding="utf-8")
    gp = block.ground_points
    (out / "ground_points.csv").write_text("point,x,y,z,sigma_x,sigma_y,sigma_z,role\n" + "".join(
        f"{p},{x[0]:.6f},{x[1]:.6f},{x[2]:.6f},{_sigma(s[0])},{_sigma(s[1])},{_sigma(s[2])},{r}\n"
        for p, x, s, r in zip(gp.ids, gp.xyz, gp.sigma, gp.role)), encoding="utf-8")
    return out
