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

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..geodesy.crs import ComputationFrame, geodetic_from_ecef
from ..linesensor.corrections import Corrections
from .orbit import OrbitSpec, aimed_at, simulated_satellite

__all__ = ["SatelliteBlockSpec", "SimulatedSatelliteBlock", "satellite_views", "simulate_satellite_block",
           "write_satellite_project"]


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


def satellite_views(spec: SatelliteBlockSpec, corrections: Corrections = Corrections(
        aberration=True, light_time=True, refraction=True)) -> list:
    """The rigorous line-sensor model of every view of ``spec`` (one per pitch angle, aimed at the target)."""
    return [simulated_satellite(aimed_at(OrbitSpec(pitch_deg=p, n_cols=spec.n_cols, n_rows=spec.n_rows, duration_s=8.0),
                                         spec.target_lon_deg, spec.target_lat_deg), corrections)
            for p in spec.pitch_deg]


def simulate_satellite_block(spec: SatelliteBlockSpec = SatelliteBlockSpec(), views=None) -> SimulatedSatelliteBlock:
    """The block of ``spec`` (module docstring); ``views``: the views' line-sensor models
    (default :func:`satellite_views`, with every physical correction)."""
    from ..georef.adapters import SatelliteSensor
    from ..rpc.fit import fit_rpc_to_sensor

    rng = np.random.default_rng(spec.seed)
    views = satellite_views(spec) if views is None else list(views)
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


def write_satellite_project(folder, spec: SatelliteBlockSpec = SatelliteBlockSpec(), control=None,
                            control_sigma_m: float = 0.05, check_points: int = 8) -> SimulatedSatelliteBlock:
    """Write a simulated satellite block as a project folder (docs/project-format.md, "Satellite and RPC images").

    ``project.toml`` (crs EPSG:4979, one sensor of ``spec.kind`` with ``spec.correction``),
    ``satellite_images.csv``, ``models/VIEW.rpb`` (RPC images) or ``models/VIEW.json`` (rigorous
    images: CSM ISDs, :func:`.csm_isd.write_csm_isd`; simulated without physical corrections,
    which an ISD does not carry), ``image_points.csv``, ``ground_points.csv`` (the 4 corners of the
    grid as control points unless ``control`` lists the point indices, ``check_points`` more as check
    points, the others tie points) and ``truth/`` (``satellite_truth.csv``: each image's simulated
    correction in the units of out/satellite_images.csv; ``points.csv``: every point).
    """
    from ..project import write_files_atomically
    from ..project.toml_file import toml_text
    from ..rpc.writers import rpb_text
    from ..satellite import read_csm_isd
    from .csm_isd import csm_isd_of

    folder = Path(folder)
    files = {}
    if spec.kind == "satellite":
        raw = satellite_views(spec, Corrections())
        isds = {f"view{k}": csm_isd_of(view) for k, view in enumerate(raw)}
        models = folder / "models"
        models.mkdir(parents=True, exist_ok=True)
        views = []
        for image_id, isd in isds.items():  # read back: the truth is the model the project's reader builds
            path = models / f"{image_id}.json"
            path.write_text(json.dumps(isd, indent=1) + "\n", encoding="utf-8")
            views.append(read_csm_isd(path).sensor())
        sim = simulate_satellite_block(spec, views)
        model_files = {image_id: f"models/{image_id}.json" for image_id in sim.image_ids}
    else:
        sim = simulate_satellite_block(spec)
        model_files = {image_id: f"models/{image_id}.rpb" for image_id in sim.image_ids}
        for image_id, rpc in zip(sim.image_ids, sim.models):
            files[model_files[image_id]] = rpb_text(rpc)
    n = spec.grid
    control = [0, n - 1, n * (n - 1), n * n - 1] if control is None else list(control)
    others = [k for k in range(len(sim.point_ids)) if k not in control]
    check = others[:: max(len(others) // max(check_points, 1), 1)][:check_points]
    files["project.toml"] = toml_text({
        "format": 1, "name": f"simulated {spec.kind} block ({len(sim.image_ids)} views)", "crs": "EPSG:4979",
        "defaults": {"image_sigma": spec.noise_px},
        "sensors": [{"id": "sat", "type": spec.kind, "correction": spec.correction}]})
    files["satellite_images.csv"] = "image,sensor,model\n" + "".join(
        f"{image_id},sat,{model_files[image_id]}\n" for image_id in sim.image_ids)
    files["image_points.csv"] = "point,image,col,row\n" + "".join(
        f"{p},{i},{c:.6f},{r:.6f}\n" for p, i, c, r in sim.observations)
    rows = [(k, "control") for k in control] + [(k, "check") for k in check]
    files["ground_points.csv"] = "point,x,y,z,sigma_x,sigma_y,sigma_z,role\n" + "".join(
        f"{sim.point_ids[k]},{sim.geodetic[k, 0]:.10f},{sim.geodetic[k, 1]:.10f},{sim.geodetic[k, 2]:.4f},"
        + (f"{control_sigma_m},{control_sigma_m},{control_sigma_m}," if role == "control" else ",,,") + f"{role}\n"
        for k, role in rows)
    files["truth/points.csv"] = "point,x,y,z\n" + "".join(
        f"{p},{g[0]:.10f},{g[1]:.10f},{g[2]:.4f}\n" for p, g in zip(sim.point_ids, sim.geodetic))
    files["truth/satellite_truth.csv"] = "image,parameter,value\n" + "".join(
        f"{image_id},{name},{value:.9g}\n" for image_id, truth in zip(sim.image_ids, sim.truth)
        for name, value in _truth_in_file_units(truth))
    write_files_atomically(folder, files)
    return sim


def _truth_in_file_units(truth):
    """(parameter, value) of a simulated correction in the units of out/satellite_images.csv."""
    from ..linesensor.trajectories import OrbitCorrections
    from ..satellite.adjustment import RPC_CORRECTION_NAMES

    if isinstance(truth, OrbitCorrections):
        values = truth.as_vector()
        return [(name, np.degrees(v) if name.startswith("attitude") else v)
                for name, v in zip(OrbitCorrections.NAMES, values)]
    return list(zip(RPC_CORRECTION_NAMES, np.asarray(truth, float)))
