"""In-memory description of a pushbroom block (optionally with frame images): validated arrays.

Pure data, as the project reader builds it (docs/project-format.md: ``[[sensors]]``, ``strips.csv``,
``trajectory.csv``, ``[trajectory]``); :mod:`.bundle` turns it into a problem of the core.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from frame.block import AdjustmentSettings, FrameBlock, GroundPointTable, ImageObservationTable

__all__ = ["TrajectorySettings", "LineImageTable", "LinescanBlock"]


@dataclass
class TrajectorySettings:
    """The ``[trajectory]`` table of ``project.toml``.

    model : {"polynomial", "gnss_imu", "orientation_fixes"}
    degree : int
        polynomial: degree in normalised time of each EO element.
    position_degree, attitude_degree : int
        gnss_imu: degrees of the per-strip corrections (-1: none).
    boresight : bool
        gnss_imu, orientation_fixes: estimate 3 misalignment angles per sensor.
    fix_interval : float
        orientation_fixes: seconds between fixes.
    interpolation_degree : int
        Degree of the Lagrange polynomials through the fixes and the GNSS/IMU samples (3: cubic
        through 4 of them); the project key ``interpolation_order``.
    fix_position_sigma, fix_attitude_sigma_rad : float
        orientation_fixes: GNSS/IMU accuracy, the weight of f_k = 0.
    smoothness_position_sigma, smoothness_attitude_sigma_rad : float
        orientation_fixes: sigma of f_{k+1} - f_k = 0.
    """

    model: str = "gnss_imu"
    degree: int = 2
    position_degree: int = 1
    attitude_degree: int = -1
    boresight: bool = True
    fix_interval: float = 2.0
    interpolation_degree: int = 3
    fix_position_sigma: float = 0.1
    fix_attitude_sigma_rad: float = float(np.radians(0.005))
    smoothness_position_sigma: float = 0.02
    smoothness_attitude_sigma_rad: float = float(np.radians(0.0005))


@dataclass
class LineImageTable:
    """Pushbroom images (``strips.csv``): one per CCD line of a strip.

    ids, strip_ids, sensor_ids, line_ids : ndarray of str (n,)
    time0_s : ndarray (n,)   time of row 0
    rows : ndarray (n,)      number of rows, or -1 where unknown
    time_tables : dict of image id -> LineDatation
        Images whose rows are not equally spaced in time (``line_times.csv``); their time0 is
        the table's time of row 0.
    """

    ids: np.ndarray
    strip_ids: np.ndarray
    sensor_ids: np.ndarray
    line_ids: np.ndarray
    time0_s: np.ndarray
    rows: np.ndarray = None
    time_tables: dict = field(default_factory=dict)

    def timing(self, k: int):
        """time0 (s) of image k, or its LineDatation (a table of row times)."""
        return self.time_tables.get(str(self.ids[k]), float(self.time0_s[k]))

    def __post_init__(self):
        self.ids = np.asarray(self.ids, dtype=str)
        self.strip_ids = np.asarray(self.strip_ids, dtype=str)
        self.sensor_ids = np.asarray(self.sensor_ids, dtype=str)
        self.line_ids = np.asarray(self.line_ids, dtype=str)
        self.time0_s = np.asarray(self.time0_s, dtype=float)
        self.rows = np.full(len(self.ids), -1, dtype=np.int64) if self.rows is None else np.asarray(self.rows, np.int64)

    def __len__(self):
        return len(self.ids)


@dataclass
class LinescanBlock:
    """A pushbroom block: sensors, strips with GNSS/IMU samples, line images, points, observations.

    ``observations`` holds the measurements of the line images; ``frame`` (optional) is a frame
    block (cameras, images, their observations) adjusted together with the strips, sharing the
    ground points and tie points by id.  All coordinates are in one Cartesian computation frame;
    ``computation_frame`` links it to the user's CRS when ``crs`` is not ``"local"``
    (:mod:`pushbroom.geodesy.linescan_frame`); the adjustment never looks at it.
    """

    name: str
    crs: str
    sensors: dict
    strips: list
    images: LineImageTable
    ground_points: GroundPointTable
    observations: ImageObservationTable
    trajectory: TrajectorySettings = field(default_factory=TrajectorySettings)
    settings: AdjustmentSettings = field(default_factory=AdjustmentSettings)
    default_image_sigma_px: float = 0.5
    frame: FrameBlock | None = None
    computation_frame: object = None
    satellite: SatelliteImages | None = None  # noqa: F821 - pushbroom.satellite.block.SatelliteImages, or None
