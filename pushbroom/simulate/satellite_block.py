"""A simulated block of satellite images over one target, with known biases, for tests and examples.

Views of one ground point from several pitch angles of the simulated orbit
(:func:`.orbit.aimed_at`: the images' centres see the target), each either

- an RPC image: an RPC00B fitted to the view's rigorous model
  (:func:`pushbroom.rpc.fit.fit_rpc_to_sensor`); the measured pixels are those of that RPC
  shifted by an image-space bias (a0, b0) px, or
- a rigorous image: the view's line-sensor model; the measured pixels are those of the model with
  orbit corrections (attitude bias and rate, position offset) applied.

Ground points lie on a grid over the part of the target every view sees, at random heights; the
measured pixels get Gaussian noise.  The adjustment starts from the unbiased models and should
recover the biases; :class:`SimulatedSatelliteBlock` has the truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geodesy.crs import ComputationFrame, geodetic_from_ecef
from ..linesensor.corrections import Corrections
from .orbit import OrbitSpec, aimed_at, simulated_satellite

__all__ = ["SatelliteBlockSpec", "SimulatedSatelliteBlock", "simulate_satellite_block"]


@dataclass(frozen=True)
class SatelliteBlockSpec:
    """What to simulate (module docstring); lengths in m, angles in degrees, pixels in px.

    ``kind``: "rpc" or "satellite"; ``correction``: the correction the biases follow ("shift" for
    RPC images; "attitude", "attitude_rate" or "attitude_position" for rigorous images).
    """

    kind: str = "rpc"
    correction: str = "shift"
    pitch_deg: tuple = (-20.0, 0.0, 20.0)
    target_lon_deg: float = 13.5
    target_lat_deg: float = 39.75
    n_cols: int = 3000
    n_rows: int = 3000
    grid: int = 8
    heights_m: tuple = (100.0, 800.0)
    noise_px: float = 0.1
    shift_bias_px: float = 3.0
    attitude_bias_rad: float = 2e-5
    attitude_rate_rad_s: float = 2e-7
    position_offset_m: float = 3.0
    seed: int = 1


@dataclass
class SimulatedSatelliteBlock:
    """The simulated images and their truth.

    ``models``: what the adjustment starts from (RPCs or line-sensor models); ``truth``: per image
    the bias (a0..b2) px or the :class:`OrbitCorrections`; ``point_ids``, ``ground_xyz`` (n, 3) in
    ``frame`` (east-north-up at the target), ``geodetic`` (n, 3) lon, lat, h;
    ``observations``: (point id, image id, col, row) rows.
    """

    spec: SatelliteBlockSpec
    image_ids: list
    models: list
    truth: list
    frame: ComputationFrame
    point_ids: np.ndarray
    ground_xyz: np.ndarray
    geodetic: np.ndarray
    observations: list


def simulate_satellite_block(spec: SatelliteBlockSpec = SatelliteBlockSpec()) -> SimulatedSatelliteBlock:
    """The block of ``spec`` (module docstring)."""
    from ..georef.adapters import SatelliteSensor
    from ..rpc.fit import fit_rpc_to_sensor

    rng = np.random.default_rng(spec.seed)
    views = [simulated_satellite(aimed_at(OrbitSpec(pitch_deg=p, n_cols=spec.n_cols, n_rows=spec.n_rows, duration_s=8.0),
                                          spec.target_lon_deg, spec.target_lat_deg),
                                 Corrections(aberration=True, light_time=True, refraction=True))
             for p in spec.pitch_deg]
    # The ground: a grid over the middle of the nadir-most view (the oblique views are foreshortened).
    centre = views[int(np.argmin(np.abs(spec.pitch_deg)))]
    c = np.linspace(spec.n_cols / 6, spec.n_cols * 5 / 6, spec.grid)
    r = np.linspace(spec.n_rows / 6, spec.n_rows * 5 / 6, spec.grid)
    col, row = (a.ravel() for a in np.meshgrid(c, r))
    heights = rng.uniform(*spec.heights_m, len(col))
    ecef = centre.localize(col, row, heights).xyz
    lon, lat, h = geodetic_from_ecef(ecef)
    frame = ComputationFrame.enu_at("EPSG:4979", spec.target_lon_deg, spec.target_lat_deg, float(np.mean(spec.heights_m)))
    xyz = (ecef - frame.origin_ecef_m) @ frame.frame_from_ecef.T
    point_ids = np.array([f"p{i}" for i in range(len(ecef))])
    image_ids = [f"view{k}" for k in range(len(views))]
    models, truth, observations = [], [], []
    for image_id, view in zip(image_ids, views):
        if spec.kind == "rpc":
            rpc, _ = fit_rpc_to_sensor(SatelliteSensor(view), (spec.heights_m[0] - 100.0, spec.heights_m[1] + 100.0))
            bias = np.zeros(6)
            bias[[0, 3]] = rng.uniform(-spec.shift_bias_px, spec.shift_bias_px, 2)
            pc, pr = rpc.project(lon, lat, h)
            measured = np.column_stack([pc + bias[0], pr + bias[3]])
            models.append(rpc)
            truth.append(bias)
        elif spec.kind == "satellite":
            trajectory = view.trajectory
            values = np.zeros(9)
            values[0:3] = rng.normal(0.0, spec.attitude_bias_rad, 3)
            if spec.correction in ("attitude_rate", "attitude_position"):
                values[3:6] = rng.normal(0.0, spec.attitude_rate_rad_s, 3)
            if spec.correction == "attitude_position":
                values[6:9] = rng.normal(0.0, spec.position_offset_m, 3)
            corrections = trajectory.corrections.with_vector(values)
            seen = view.with_trajectory(trajectory.with_corrections(corrections)).project(ecef)
            if not np.all(seen.ok):
                raise ValueError(f"simulate_satellite_block: {int((~seen.ok).sum())} ground points fall outside "
                                 f"{image_id}; use a smaller pitch or a larger image")
            measured = np.column_stack([seen.col, seen.row])
            models.append(view)
            truth.append(corrections)
        else:
            raise ValueError(f"simulate_satellite_block: kind must be 'rpc' or 'satellite', found {spec.kind!r}")
        measured = measured + rng.normal(0.0, spec.noise_px, measured.shape)
        observations += [(str(p), image_id, float(cr[0]), float(cr[1])) for p, cr in zip(point_ids, measured)]
    return SimulatedSatelliteBlock(spec, image_ids, models, truth, frame, point_ids, xyz,
                                   np.column_stack([lon, lat, h]), observations)
