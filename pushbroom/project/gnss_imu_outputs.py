"""The result files of frame GNSS/IMU observations as recorded (``[gnss_imu]``, :mod:`frame.gnss_imu`).

- ``gnss_imu.toml``: per camera the adjusted lever arm (m) and boresight (deg) with posterior
  sigmas (0 where fixed), in the keys of ``[gnss_imu]``;
- ``gnss_strips.csv``: per strip the GNSS shift (m) and drift (m/s) with posterior sigmas
  (``strip,shift_x,shift_y,shift_z,drift_x,drift_y,drift_z,sigma_shift_x,...``);
- the extension key ``gnss_imu`` of report.json and a section of report.txt.
"""

from __future__ import annotations

import io

import numpy as np

from frame.gnss_imu import BORESIGHT_SET, LEVER_ARM_SET, STRIP_SET

from .statistics_report import value_with_sigma
from .toml_file import toml_text

__all__ = ["gnss_imu_result", "gnss_imu_files", "gnss_imu_report", "gnss_imu_text"]

_STRIP_COLUMNS = ("shift_x", "shift_y", "shift_z", "drift_x", "drift_y", "drift_z")


def gnss_imu_result(result):
    """The lever arms, boresights and strip corrections of a block's result, or None."""
    return getattr(result, "components", {}).get("frame")


def _number(value) -> float:
    return float(value) if np.isfinite(value) else float("nan")


def gnss_imu_files(result) -> dict:
    """``gnss_imu.toml`` and ``gnss_strips.csv`` ({} without GNSS/IMU observations as recorded)."""
    part = gnss_imu_result(result)
    if part is None:
        return {}
    lever, bore = part[LEVER_ARM_SET], part[BORESIGHT_SET]
    cameras = [{"id": camera_id,
                "lever_arm": [_number(v) for v in lever["values"][k]],
                "lever_arm_sigma": [_number(v) for v in lever["sigma"][k]],
                "boresight": [_number(v) for v in np.degrees(bore["values"][k])],
                "boresight_sigma": [_number(v) for v in np.degrees(bore["sigma"][k])]}
               for k, camera_id in enumerate(lever["ids"])]
    files = {"gnss_imu.toml": toml_text(
        {"strip_correction": part["strip_correction"], "cameras": cameras},
        "adjusted GNSS lever arm (m, image system x, y, z) and IMU boresight (deg, omega, phi, kappa; M = dM M_imu)\n"
        "per camera; posterior sigmas, 0 where fixed")}
    if part["strip_correction"] != "none":
        strips = part[STRIP_SET]
        out = io.StringIO()
        out.write("strip," + ",".join(_STRIP_COLUMNS) + "," + ",".join(f"sigma_{c}" for c in _STRIP_COLUMNS) + "\n")
        for k, strip_id in enumerate(strips["ids"]):
            cells = [f"{v:.6f}" if np.isfinite(v) else "" for v in np.r_[strips["values"][k], strips["sigma"][k]]]
            out.write(f"{strip_id}," + ",".join(cells) + "\n")
        files["gnss_strips.csv"] = out.getvalue()
    return files


def gnss_imu_report(result) -> dict:
    """The extension key ``gnss_imu`` of report.json ({} without it)."""
    part = gnss_imu_result(result)
    if part is None:
        return {}
    lever, bore = part[LEVER_ARM_SET], part[BORESIGHT_SET]

    def listed(values):
        return [None if not np.isfinite(v) else round(float(v), 6) for v in values]

    return {"gnss_imu": {
        "strip_correction": part["strip_correction"],
        "cameras": [{"camera": camera_id, "lever_arm_m": listed(lever["values"][k]),
                     "lever_arm_sigma_m": listed(lever["sigma"][k]),
                     "boresight_deg": listed(np.degrees(bore["values"][k])),
                     "boresight_sigma_deg": listed(np.degrees(bore["sigma"][k]))}
                    for k, camera_id in enumerate(lever["ids"])]}}


def gnss_imu_text(result) -> str:
    """report.txt: the lever arms and boresights, and the range of the strip corrections."""
    part = gnss_imu_result(result)
    if part is None:
        return ""
    lever, bore = part[LEVER_ARM_SET], part[BORESIGHT_SET]
    out = io.StringIO()
    out.write("\n  GNSS/IMU as recorded (value +- posterior sigma; 'fixed' where not estimated)\n")

    def cell(value, sigma, free, digits):
        return value_with_sigma(value, sigma, free, f"+.{digits}f")

    for k, camera_id in enumerate(lever["ids"]):
        out.write(f"  {camera_id}: lever arm (m) " + ", ".join(
            cell(v, s, f, 4) for v, s, f in zip(lever["values"][k], lever["sigma"][k], lever["free"][k])) + "\n")
        out.write(f"  {camera_id}: boresight (deg) " + ", ".join(
            cell(v, s, f, 5) for v, s, f in zip(np.degrees(bore["values"][k]), np.degrees(bore["sigma"][k]),
                                                bore["free"][k])) + "\n")
    if part["strip_correction"] != "none":
        strips = part[STRIP_SET]
        shift = strips["values"][:, :3]
        out.write(f"  strip corrections ({part['strip_correction']}, {len(strips['ids'])} strips, gnss_strips.csv): "
                  f"shift up to {np.max(np.abs(shift)):.3f} m")
        if part["strip_correction"] == "shift_drift":
            out.write(f", drift up to {np.max(np.abs(strips['values'][:, 3:])):.4f} m/s")
        out.write("\n")
    return out.getvalue()
