"""Sensor model files: one TOML file describing one oriented image, loaded into a sensor object.

The file names its model with ``type``; :data:`MODEL_LOADERS` maps each type to a loader, so
the line scanner, RPC, empirical and satellite models register theirs there
(:mod:`pushbroom.georef.model_loaders`, formats in docs/ortho.md): ``"linescan"``, ``"rpc"``,
``"dlt"``, ``"affine"``, ``"satellite"``.  The frame camera's, ``type = "frame"``:

.. code-block:: toml

    type = "frame"
    crs = "local"                  # or a CRS pyproj accepts, e.g. "EPSG:32632"
    [camera]
    focal_length = 120.0           # mm
    pixel_size = 0.012             # mm
    width = 7680                   # px
    height = 13824                 # px
    principal_point = [0.0, 0.0]   # mm, optional
    [exterior]
    x = 1000.0                     # m, perspective centre
    y = 2000.0
    z = 1500.0
    omega = 0.1                    # degrees, M = M_kappa M_phi M_omega (docs/project-format.md)
    phi = -0.2
    kappa = 90.0
"""

from __future__ import annotations

import math
from pathlib import Path

from frame.camera import FrameCamera
from frame.errors import ProjectFormatError

from ..project.schema import FRAME_MODEL, MODEL_TYPE_KEY
from ..project.toml_file import load_toml
from ..project.validation import Choice, KeyPath
from .sensor import FrameSensor

__all__ = ["MODEL_LOADERS", "load_sensor_model"]


def _load_frame(config: dict, path) -> FrameSensor:
    at = KeyPath(Path(path))
    values = FRAME_MODEL.read(config, at)
    cam, eo = values["camera"], values["exterior"]
    camera = at.key("camera").checked(lambda: FrameCamera(
        focal_length_mm=cam["focal_length"], pixel_size_mm=cam["pixel_size"], width=cam["width"],
        height=cam["height"], principal_point_mm=tuple(cam["principal_point"])))
    position = [eo[k] for k in ("x", "y", "z")]
    opk = [math.radians(eo[k]) for k in ("omega", "phi", "kappa")]
    return at.key("crs").checked(lambda: FrameSensor.from_opk(camera, position, opk, crs=values["crs"]))


#: ``type`` -> loader(config dict, path) returning a sensor of :mod:`pushbroom.georef.sensor`.
MODEL_LOADERS = {"frame": _load_frame}


def _register_other_models():
    from . import model_loaders as m

    MODEL_LOADERS.update({"linescan": m.load_linescan, "rpc": m.load_rpc, "dlt": m.load_empirical,
                          "affine": m.load_empirical, "satellite": m.load_satellite})


_register_other_models()


def load_sensor_model(path):
    """Load a sensor model file (module docstring).

    Raises
    ------
    ProjectFormatError
        Naming the file and the key at fault.
    """
    path = Path(path)
    if not path.is_file():
        raise ProjectFormatError("sensor model file not found", path=path)
    config = load_toml(path)
    at = KeyPath(path)
    if MODEL_TYPE_KEY not in config:
        raise at.key(MODEL_TYPE_KEY).error(f"missing required key {MODEL_TYPE_KEY!r}: expected "
                                           f"{Choice(tuple(sorted(MODEL_LOADERS))).expected()}")
    kind = Choice(tuple(sorted(MODEL_LOADERS))).read(config[MODEL_TYPE_KEY], at.key(MODEL_TYPE_KEY))
    return MODEL_LOADERS[kind](config, path)
