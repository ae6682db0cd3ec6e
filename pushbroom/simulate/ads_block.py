"""Synthetic three-line (ADS-style) pushbroom block with its truth beside it.

* **Sensor.** :func:`pushbroom.linescan.ads_sensor`: f = 62.5 mm, 6.5 um pixels, 12,000
  detectors, 1.25 ms line period, panchromatic lines 27 deg forward, 2 deg and 14 deg backward.
* **Flight.** ``strips`` strips along object X, flown back and forth (kappa 0 towards +X, 180 deg
  towards -X), ``strip_spacing_m`` apart in Y, at ``height_m`` above the mean terrain, at the
  speed that makes the along-track sample equal the GSD (v = GSD / line period).  Every strip
  covers the ground X in [0, ``length_m``] with all three lines.
* **True motion.** Straight lines plus sinusoidal wander: Y, Z of amplitude 2 m, 1.5 m; omega,
  phi of 0.4 deg and kappa of 0.3 deg with periods of 6-15 s and random phases (turbulence that a
  low-degree polynomial cannot follow: the reason for GNSS/IMU).
* **GNSS/IMU.** Samples at ``gnss_rate_hz``: positions = truth + per-strip offset and drift
  (each axis of magnitude uniform in ``gnss_offset_m`` and ``gnss_drift_m``, random sign; the
  drift is the change from the strip's middle to its end) + white noise ``gnss_noise_m``;
  attitude M_imu = dM^T M_true with white noise of ``imu_noise_deg`` per axis, where dM is the
  true boresight misalignment (``boresight_deg``) on the left of M (docs/project-format.md).
* **Points.** Tie points on a jittered grid of ``tie_spacing_m`` over the block, control points
  at the 4 corners of the block (on the centre lines of the outer strips) and, when
  ``control_points`` > 4, the others at random positions over the same area as the check
  points (truth + noise of ``control_sigma_m``), ``check_points`` check points inside
  the block (between the centre lines of the outer strips, where the strips overlap; written with
  the same noise).
  Each is projected into every line image by :func:`pushbroom.linescan.project` with the true
  trajectory; observations = projection + normal noise ``sigma_px`` in col and row.
* **Terrain.** Z = ``terrain_base_m`` + ``terrain_amplitude_m`` sin waves of 1.5-3 km.
* **Calibration errors.** ``line_calibration`` ({line id: {parameter: value}} in file units,
  :mod:`pushbroom.linescan.calibration`: e.g. ``{"F27": {"c2": 0.005}}`` bends the forward line
  by 0.77 px at its ends) and ``focal_length_error_mm`` are applied to the true sensor that
  images the points; the block carries the nominal sensor.  :func:`bent_line_spec` is such a
  block; the truth is written to ``truth/calibration.json``.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from frame.block import AdjustmentSettings, GroundPointTable, ImageObservationTable
from frame.errors import InputError
from frame.rotation import opk_from_rotation, rotation_matrix

from ..linescan.block import LinescanBlock, LineImageTable, TrajectorySettings
from ..linescan.calibration import LineCalibration
from ..linescan.interpolation import SampledTrajectory
from ..linescan.image_model import line_image_model
from ..linescan.sensor import ads_sensor
from ..linescan.trajectory import Strip

__all__ = ["AdsBlockSpec", "SimulatedAdsBlock", "simulate_ads_block", "write_ads_project", "bent_line_spec"]


@dataclass
class AdsBlockSpec:
    """Everything that defines a synthetic ADS block (defaults: the acceptance block)."""

    strips: int = 3
    length_m: float = 2000.0
    strip_spacing_m: float = 1000.0
    height_m: float = 2000.0
    terrain_base_m: float = 300.0
    terrain_amplitude_m: float = 25.0
    tie_spacing_m: float = 120.0
    check_points: int = 20
    control_points: int = 4
    control_sigma_m: tuple = (0.01, 0.01, 0.02)
    sigma_px: float = 0.3
    gnss_rate_hz: float = 200.0
    gnss_offset_m: tuple = (0.05, 0.10)
    gnss_drift_m: tuple = (0.05, 0.10)
    gnss_noise_m: float = 0.005
    imu_noise_deg: float = 0.0002
    boresight_deg: tuple = (0.05, -0.04, 0.03)
    start_time_s: float = 345600.0
    strip_gap_s: float = 120.0
    margin_s: float = 0.5
    seed: int = 7
    model: str = "gnss_imu"
    #: {line id: {parameter: value}} true calibration of the CCD lines (file units: mm, ppm, deg).
    line_calibration: dict = field(default_factory=dict)
    #: True focal length minus the nominal one (mm).
    focal_length_error_mm: float = 0.0


@dataclass
class SimulatedAdsBlock:
    """The block as adjusted (``block``) and the truth it was made from."""

    spec: AdsBlockSpec
    block: LinescanBlock
    true_trajectories: list  # SampledTrajectory per strip
    true_boresight_rad: np.ndarray
    true_points: dict  # id -> xyz
    gnss_offset_m: np.ndarray  # (strips, 3)
    gnss_drift_m: np.ndarray  # (strips, 3)
    gsd_m: float = 0.0
    stats: dict = field(default_factory=dict)
    #: The sensor that imaged the points (nominal sensor + the spec's calibration errors).
    true_sensor: object = None


def _terrain(rng, spec):
    k = rng.uniform(2 * np.pi / 3000, 2 * np.pi / 1500, 3)
    angle = rng.uniform(0, 2 * np.pi, 3)
    phase = rng.uniform(0, 2 * np.pi, 3)
    weight = np.array([0.5, 0.3, 0.2])

    def height(x, y):
        s = sum(w * np.sin(kk * (np.cos(a) * x + np.sin(a) * y) + p) for w, kk, a, p in zip(weight, k, angle, phase))
        return spec.terrain_base_m + spec.terrain_amplitude_m * s

    return height


def simulate_ads_block(spec: AdsBlockSpec | None = None) -> SimulatedAdsBlock:
    """Simulate a three-line block (deterministic given ``spec.seed``)."""
    spec = spec or AdsBlockSpec()
    streams = [np.random.default_rng(s) for s in np.random.SeedSequence(spec.seed).spawn(6)]
    rng_terrain, rng_motion, rng_gnss, rng_points, rng_noise, rng_control = streams
    sensor = ads_sensor()
    unknown = set(spec.line_calibration) - set(sensor.lines)
    if unknown:
        raise InputError(f"AdsBlockSpec.line_calibration: unknown line(s) {sorted(unknown)}; the lines are {list(sensor.lines)}")
    true_sensor = sensor.with_calibration(
        sensor.focal_length_mm + spec.focal_length_error_mm,
        {lid: LineCalibration.from_file_units(v) for lid, v in spec.line_calibration.items()})
    height = _terrain(rng_terrain, spec)
    flying_z = spec.terrain_base_m + spec.height_m
    gsd = sensor.gsd_m(spec.height_m)
    speed = gsd / sensor.line_period_s
    ahead = max(abs(line.x_mm) for line in sensor.lines.values()) / sensor.focal_length_mm * spec.height_m
    flight_from, flight_to = -ahead - 50.0, spec.length_m + ahead + 50.0
    duration = (flight_to - flight_from) / speed + 2 * spec.margin_s
    dt = 1.0 / spec.gnss_rate_hz
    boresight = np.radians(np.asarray(spec.boresight_deg, dtype=float))
    d_m = rotation_matrix(*boresight)

    strips, truths, images = [], [], {"ids": [], "strip": [], "sensor": [], "line": [], "time0": [], "rows": []}
    offsets, drifts = np.zeros((spec.strips, 3)), np.zeros((spec.strips, 3))
    for s in range(spec.strips):
        t0 = spec.start_time_s + s * spec.strip_gap_s
        times = t0 + np.arange(int(np.ceil(duration / dt)) + 1) * dt
        u = times - times[0] - spec.margin_s
        forward = s % 2 == 0
        along = flight_from + speed * u if forward else flight_to - speed * u
        y_line = s * spec.strip_spacing_m
        periods = rng_motion.uniform(6.0, 15.0, 5)
        phases = rng_motion.uniform(0, 2 * np.pi, 5)
        wave = [np.sin(2 * np.pi * u / p + ph) for p, ph in zip(periods, phases)]
        position = np.stack([along, y_line + 2.0 * wave[0], flying_z + 1.5 * wave[1]], axis=1)
        opk = np.stack([np.radians(0.4) * wave[2], np.radians(0.4) * wave[3],
                        (0.0 if forward else np.pi) + np.radians(0.3) * wave[4]], axis=1)
        true_rotation = rotation_matrix(opk[:, 0], opk[:, 1], opk[:, 2])
        truth = SampledTrajectory(times, position, true_rotation, degree=3)
        truths.append(truth)
        # GNSS/IMU errors.
        sign = rng_gnss.choice([-1.0, 1.0], (2, 3))
        offsets[s] = sign[0] * rng_gnss.uniform(*spec.gnss_offset_m, 3)
        drifts[s] = sign[1] * rng_gnss.uniform(*spec.gnss_drift_m, 3)
        tau = (times - 0.5 * (times[0] + times[-1])) / (0.5 * (times[-1] - times[0]))
        gnss = position + offsets[s] + tau[:, None] * drifts[s] + rng_gnss.normal(0, spec.gnss_noise_m, position.shape)
        noise = rotation_matrix(*np.radians(rng_gnss.normal(0, spec.imu_noise_deg, (3, len(times)))))
        imu = noise @ d_m.T @ true_rotation
        imu_opk = np.stack(opk_from_rotation(imu), axis=1)
        sigma = np.tile([0.1, 0.1, 0.1, np.radians(0.005), np.radians(0.005), np.radians(0.008)], (len(times), 1))
        strip_id = f"S{s + 1}"
        rows = int((duration - 2 * spec.margin_s) / sensor.line_period_s)
        line_images = {}
        for line in sensor.lines.values():
            image_id = f"{strip_id}_{line.id}"
            line_images[image_id] = (line.id, times[0] + spec.margin_s, rows)
            images["ids"].append(image_id)
            images["strip"].append(strip_id)
            images["sensor"].append(sensor.id)
            images["line"].append(line.id)
            images["time0"].append(times[0] + spec.margin_s)
            images["rows"].append(rows)
        strips.append(Strip(strip_id, sensor.id, times, gnss, imu_opk, sigma, line_images))

    # Points.
    y_min, y_max = -0.45 * sensor.detectors * gsd, (spec.strips - 1) * spec.strip_spacing_m + 0.45 * sensor.detectors * gsd
    gx = np.arange(spec.tie_spacing_m / 2, spec.length_m, spec.tie_spacing_m)
    gy = np.arange(y_min + spec.tie_spacing_m / 2, y_max, spec.tie_spacing_m)
    xx, yy = np.meshgrid(gx, gy)
    tie_xy = np.stack([xx.ravel(), yy.ravel()], 1) + rng_points.uniform(-0.3, 0.3, (xx.size, 2)) * spec.tie_spacing_m
    # Control at the 4 corners of the block: on the outer strips' centre lines, seen by two strips.
    inset = 0.03 * spec.length_m
    y_first, y_last = (0.0, (spec.strips - 1) * spec.strip_spacing_m) if spec.strips > 1 else (y_min + inset, y_max - inset)
    control_xy = np.array([[inset, y_first], [spec.length_m - inset, y_first],
                           [inset, y_last], [spec.length_m - inset, y_last]])
    if spec.control_points < 4:
        raise InputError(f"control_points: expected at least 4 (the block corners), found {spec.control_points}")
    if spec.control_points > 4:
        # Their own random stream: the block of the default spec stays what it was.
        rng_extra = np.random.default_rng(np.random.SeedSequence(spec.seed).spawn(7)[6])
        extra = spec.control_points - 4
        extra_y = (spec.strips - 1) * spec.strip_spacing_m if spec.strips > 1 else y_max - y_min - 2 * inset
        control_xy = np.vstack([control_xy, np.stack([
            rng_extra.uniform(0.03, 0.97, extra) * spec.length_m,
            (y_first if spec.strips > 1 else y_min + inset) + rng_extra.uniform(0.0, 1.0, extra) * extra_y], 1)])
    # Check points inside the block: between the outer strips' centre lines, where strips overlap.
    check_y = (spec.strips - 1) * spec.strip_spacing_m if spec.strips > 1 else 0.5 * (y_max - y_min)
    check_xy = np.stack([rng_points.uniform(0.05, 0.95, spec.check_points) * spec.length_m,
                         (0.0 if spec.strips > 1 else y_min) + rng_points.uniform(0.0, 1.0, spec.check_points) * check_y], 1)
    all_xy = np.vstack([control_xy, check_xy, tie_xy])
    xyz = np.hstack([all_xy, height(all_xy[:, 0], all_xy[:, 1])[:, None]])
    n_control = len(control_xy)
    ids = np.array([f"C{i + 1}" for i in range(n_control)] + [f"K{i + 1}" for i in range(spec.check_points)]
                   + [f"T{i + 1}" for i in range(len(tie_xy))])
    role = np.array(["control"] * n_control + ["check"] * spec.check_points + ["tie"] * len(tie_xy))

    obs_point, obs_image, col_row = [], [], []
    for s, strip in enumerate(strips):
        for image_id, (line_id, time0, rows) in strip.images.items():
            res = line_image_model(true_sensor, line_id, time0, truths[s], rows).project(xyz)
            ok = np.flatnonzero(res.ok)
            obs_point.append(ok)
            obs_image.extend([image_id] * len(ok))
            col_row.append(np.stack([res.col[ok], res.row[ok]], 1))
    obs_point = np.concatenate(obs_point)
    col_row = np.vstack(col_row)
    col_row = col_row + rng_noise.normal(0, spec.sigma_px, col_row.shape)
    # Keep points seen at least twice.
    rays = np.bincount(obs_point, minlength=len(ids))
    keep = rays[obs_point] >= 2
    obs_point, col_row = obs_point[keep], col_row[keep]
    obs_image = np.asarray(obs_image)[keep]

    given = role != "tie"
    sigma = np.tile(np.asarray(spec.control_sigma_m, dtype=float), (int(given.sum()), 1))
    measured = xyz[given] + rng_control.normal(0, 1, sigma.shape) * sigma
    ground = GroundPointTable(ids[given], measured, sigma, role[given])
    observations = ImageObservationTable(ids[obs_point], obs_image, col_row, np.full(len(obs_point), np.nan))
    block = LinescanBlock(
        name=f"Synthetic ADS block: {spec.strips} strips x 3 lines, GSD {gsd:.3f} m (seed {spec.seed})",
        crs="local",
        sensors={sensor.id: sensor},
        strips=strips,
        images=LineImageTable(images["ids"], images["strip"], images["sensor"], images["line"], images["time0"],
                              images["rows"]),
        ground_points=ground,
        observations=observations,
        trajectory=TrajectorySettings(model=spec.model),
        settings=AdjustmentSettings(),
        default_image_sigma_px=spec.sigma_px,
    )
    stats = {"gsd_m": gsd, "speed_m_s": speed, "strip_duration_s": duration, "points": int(len(ids)),
             "image_observations": int(len(obs_point)), "trajectory_samples_per_strip": int(len(strips[0].times_s))}
    return SimulatedAdsBlock(spec, block, truths, boresight, dict(zip(ids.tolist(), xyz)), offsets, drifts, gsd, stats,
                             true_sensor)


def write_ads_project(sim: SimulatedAdsBlock, out_dir) -> Path:
    """Write the block as a project folder (docs/project-format.md) and its truth into ``out_dir/truth``."""
    from ..project.linescan_writer import write_linescan_project

    out = Path(out_dir)
    write_linescan_project(sim.block, out)
    truth = out / "truth"
    truth.mkdir(parents=True, exist_ok=True)
    lines = ["strip,time,x,y,z,omega,phi,kappa\n"]
    for strip, traj in zip(sim.block.strips, sim.true_trajectories):
        opk = np.degrees(np.stack(opk_from_rotation(traj.rotations), 1))
        for t, p, a in zip(traj.times_s, traj.positions_m, opk):
            lines.append(f"{strip.id},{t:.6f},{p[0]:.6f},{p[1]:.6f},{p[2]:.6f},{a[0]:.10f},{a[1]:.10f},{a[2]:.10f}\n")
    (truth / "trajectory.csv").write_text("".join(lines))
    pts = ["point,x,y,z\n"] + [f"{k},{v[0]:.6f},{v[1]:.6f},{v[2]:.6f}\n" for k, v in sim.true_points.items()]
    (truth / "points.csv").write_text("".join(pts))
    doc = {"spec": asdict(sim.spec), "derived": sim.stats, "boresight_deg": np.degrees(sim.true_boresight_rad).tolist(),
           "gnss_offset_m": sim.gnss_offset_m.tolist(), "gnss_drift_m": sim.gnss_drift_m.tolist()}
    (truth / "spec.json").write_text(json.dumps(doc, indent=2) + "\n")
    sensor = sim.true_sensor
    calibration = {"sensor": sensor.id, "focal_length_mm": sensor.focal_length_mm,
                   "focal_length_error_mm": sim.spec.focal_length_error_mm,
                   "lines": {lid: line.calibration.to_file_units() for lid, line in sensor.lines.items()},
                   "units": dict(zip(("dx", "dy", "scale", "rotation", "c2", "c3"), ("mm", "mm", "ppm", "deg", "mm", "mm")))}
    (truth / "calibration.json").write_text(json.dumps(calibration, indent=2) + "\n")
    return out


def bent_line_spec(bending_px: float = 0.8, focal_length_error_mm: float = 0.02, **kwargs) -> AdsBlockSpec:
    """A block whose CCD lines are bent and whose focal length is wrong.

    The three lines are bent by (+1, -0.6, -0.8) x ``bending_px`` at their ends (c2, Legendre P2)
    and F27 and B14 also by an S-shape (c3) of 0.4 x ``bending_px``; the true focal length is the
    nominal one plus ``focal_length_error_mm``.  Other spec fields as ``kwargs``.
    """
    pixel = ads_sensor().pixel_size_mm
    b = bending_px * pixel
    lines = {"F27": {"c2": 1.0 * b, "c3": 0.4 * b}, "N02": {"c2": -0.6 * b}, "B14": {"c2": -0.8 * b, "c3": -0.4 * b}}
    return AdsBlockSpec(line_calibration=lines, focal_length_error_mm=focal_length_error_mm, **kwargs)


def demo_ads_spec() -> AdsBlockSpec:
    """Spec of the bundled demo block ``pushbroom/data/demo_ads`` (small: 2 strips over 800 m, 100 Hz)."""
    return AdsBlockSpec(strips=2, length_m=800.0, tie_spacing_m=100.0, check_points=8, gnss_rate_hz=100.0, seed=2024)


def write_ads_demo(out_dir) -> SimulatedAdsBlock:
    """Write the bundled ADS demo block into ``out_dir``; the committed copy is exactly this."""
    sim = simulate_ads_block(demo_ads_spec())
    write_ads_project(sim, out_dir)
    return sim
