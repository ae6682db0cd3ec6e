"""Loaders of the sensor model files of the line scanner, RPC, empirical and satellite models.

Registered in :data:`pushbroom.georef.model_file.MODEL_LOADERS`; the file formats are in
docs/ortho.md and their keys, types and ranges declared in :mod:`pushbroom.project.schema`.
Paths inside a model file are relative to the file's folder.  Every error is a
:class:`~frame.errors.ProjectFormatError` naming the model file and the key.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from frame.errors import InputError
from frame.rotation import rotation_matrix

from ..project.schema import EMPIRICAL_MODELS, LINESCAN_MODEL, RPC_MODEL, SATELLITE_MODEL
from ..project.toml_file import toml_text
from ..project.validation import KeyPath

__all__ = ["load_linescan", "load_rpc", "load_empirical", "load_satellite", "empirical_model_toml"]


def _file(name: str, at: KeyPath) -> Path:
    """The file ``name`` of key ``at``, relative to the model file's folder; refused if absent."""
    target = Path(at.file).parent / name
    if not target.is_file():
        raise at.error(f"file {str(target)!r} not found")
    return target


def load_linescan(config: dict, path):
    """``type = "linescan"``: one CCD-line image of a strip (:class:`~.adapters.LineScanSensor`)."""
    from ..linescan.sensor import CcdLine, LineSensor
    from .adapters.linescan import BoresightTrajectory, LineScanSensor, read_trajectory_samples

    at = KeyPath(Path(path))
    values = LINESCAN_MODEL.read(config, at)
    s, line = values["sensor"], values["line"]
    sensor = at.key("sensor").checked(lambda: LineSensor(
        s["id"], s["focal_length"], s["pixel_size"], s["detectors"], s["line_period"],
        [CcdLine(line["id"], line["x"], line["y_offset"])], tuple(s["principal_point"])))
    trajectory = read_trajectory_samples(_file(values["trajectory"], at.key("trajectory")), strip=values["strip"],
                                         degree=values["interpolation_order"])
    if values["boresight"] is not None:
        trajectory = BoresightTrajectory(trajectory, rotation_matrix(*np.radians(values["boresight"])))
    return at.key("crs").checked(lambda: LineScanSensor(sensor, line["id"], values["time0"], trajectory,
                                                        values["rows"], crs=values["crs"]))


def load_rpc(config: dict, path):
    """``type = "rpc"``: an RPC file of any supported format (:class:`~.adapters.RPCSensor`)."""
    from .adapters.rpc import RPCSensor

    at = KeyPath(Path(path))
    values = RPC_MODEL.read(config, at)
    target = _file(values["file"], at.key("file"))
    return at.key("file").checked(lambda: RPCSensor.from_file(target, values["width"], values["height"]))


def load_empirical(config: dict, path):
    """``type = "dlt"`` or ``"affine"``: a fitted model's normalised coefficients (:class:`~.adapters.EmpiricalSensor`)."""
    from ..empirical import AffineModel, DLTModel
    from ..empirical.fitting import FitResult
    from ..empirical.normalisation import Normalisation
    from .adapters.empirical import EmpiricalSensor

    at = KeyPath(Path(path))
    values = EMPIRICAL_MODELS[config["type"]].read(config, at)
    c = np.array(values["coefficients"])
    n = len(c)
    norms = [Normalisation(np.array(values[key]["offset"]), np.array(values[key]["scale"]))
             for key in ("ground_normalisation", "image_normalisation")]
    fit = FitResult(coefficients=c, covariance=np.full((n, n), np.nan), sigma0=float("nan"), redundancy=0,
                    residuals=np.zeros((0, 2)), converged=True, iterations=0, input_normalisation=norms[0],
                    output_normalisation=norms[1])
    model = (DLTModel if config["type"] == "dlt" else AffineModel)(fit)
    return at.key("crs").checked(lambda: EmpiricalSensor(model, values["width"], values["height"], crs=values["crs"]))


def empirical_model_toml(model, width: int, height: int, crs="local") -> str:
    """The model file (``type = "dlt"`` / ``"affine"``) of a fitted DLTModel or AffineModel."""
    from ..empirical import AffineModel, DLTModel
    from .crs_transforms import as_crs, crs_label

    if not isinstance(model, (DLTModel, AffineModel)):
        raise InputError(f"empirical_model_toml: expected a DLTModel or AffineModel, found {type(model).__name__}")
    crs_obj = as_crs(crs, "crs")
    label = "local" if crs_obj is None else (crs_label(crs_obj) if crs_obj.to_epsg() else crs_obj.to_wkt())
    gn, im = model.ground_normalisation, model.image_normalisation
    document = {
        "type": "dlt" if isinstance(model, DLTModel) else "affine", "crs": label, "width": int(width),
        "height": int(height), "coefficients": np.asarray(model.coefficients, dtype=float),
        "ground_normalisation": {"offset": np.asarray(gn.offset, float), "scale": np.asarray(gn.scale, float)},
        "image_normalisation": {"offset": np.asarray(im.offset, float), "scale": np.asarray(im.scale, float)},
    }
    return toml_text(document, "An empirical sensor model file (docs/ortho.md): coefficients of the normalised\n"
                               "equations of pushbroom.empirical, with their normalisations")


def load_satellite(config: dict, path):
    """``type = "satellite"``: WorldView XML or DIMAP v2 metadata (:class:`~.adapters.SatelliteSensor`)."""
    from .adapters.satellite import SatelliteSensor

    at = KeyPath(Path(path))
    values = SATELLITE_MODEL.read(config, at)
    target = _file(values["metadata"], at.key("metadata"))
    return at.key("metadata").checked(lambda: SatelliteSensor.from_metadata(
        target, aberration=values["aberration"], refraction=values["refraction"]))

