"""The schema of every input: ``project.toml``, the project CSV files, the sensor model files and
the CSV files of the command line (``georef``, ``rpc``, ``ortho``).

One declaration per key and per column: its type, range, default, choices, and so the key path
or column that a refusal names.  The readers (:mod:`.reader` and its plugins :mod:`.frame_reader`,
:mod:`.linescan_reader`, :mod:`.satellite_reader`, and :mod:`pushbroom.georef.model_file`) read
their values through these declarations and add only what needs context (a list of names that
depends on the self-calibration set, an image point inside its image).  The building blocks are
in :mod:`.validation`; the ranges are documented in docs/project-format.md ("Ranges").

Ranges, and why (a real project never comes near them; a value beyond is a unit or column
error, or would overflow the arithmetic):

- coordinates in metres (Cartesian, projected, geocentric; heights): |v| <= 1e8 (100,000 km,
  more than twice the radius of the geostationary orbit);
- longitudes -180 .. 360 and latitudes -90 .. 90 degrees in a geographic CRS;
- angles |v| <= 3600 degrees (ten turns: room for unwrapped headings);
- times |t| <= 1e10 s (GPS or Unix seconds run to about 2e9);
- pixel coordinates |v| <= 1e9 px, focal-plane lengths |v| <= 1e5 mm;
- sigmas: 0 (fixed) or 1e-30 .. 1e6 in their unit, so that weights 1/sigma^2 stay below 1e60;
- correlations of coordinates: -1 .. 1 (and positive definite together, :mod:`.correlations`);
- image sizes 1 .. 10^6 px (width, height, detectors), rows of a line image 1 .. 10^9;
- polynomial degrees and Lagrange degrees (``interpolation_order``) <= 20, self-calibration degrees <= 10 (880
  parameters for ``fourier``), ``max_iterations`` <= 10^6.
"""

from __future__ import annotations

from frame.self_calibration import SET_NAMES

from ..linescan.calibration import LINE_PARAMETERS, LINE_UNITS
from .validation import (
    REQUIRED,
    Array,
    Boolean,
    Choice,
    ChoiceCells,
    Column,
    CountCells,
    CsvSchema,
    IdCells,
    Integer,
    Key,
    Names,
    Number,
    NumberCells,
    ParameterTable,
    Range,
    SigmaCells,
    String,
    Table,
    TableArray,
)

__all__ = [
    # ranges
    "COORDINATE_M", "LONGITUDE_DEG", "LATITUDE_DEG", "ANGLE_DEG", "TIME_S", "PIXEL_PX", "FOCAL_PLANE_MM",
    "LENGTH_MM", "SIGMA_MINIMUM", "SIGMA_MAXIMUM", "sigma_range", "IMAGE_SIZE", "ROWS_MAXIMUM", "DEGREE_MAXIMUM",
    "SELF_CALIBRATION_DEGREE_MAXIMUM", "coordinate_cells",
    # project.toml
    "FORMAT_VERSION", "PROJECT", "DEFAULTS", "ADJUSTMENT", "NAVIGATION", "CAMERA", "SENSOR_TYPES", "SENSOR_KIND",
    "LINESCAN_SENSOR", "LINE", "TRAJECTORY", "GNSS_IMU", "GNSS_IMU_FREE", "STRIP_CORRECTIONS", "RPC_SENSOR", "SATELLITE_SENSOR", "RPC_CORRECTIONS",
    "SATELLITE_CORRECTIONS", "ROBUST_CHOICES", "OBJECT_SPACES", "TRAJECTORY_MODELS", "FRAME_FREE", "SENSOR_FREE",
    "LINE_FREE", "DEFAULT_IMAGE_SIGMA_PX", "SIGMA_PX", "SIGMA_MM", "SELF_CALIBRATION_VALUE", "SELF_CALIBRATION_SIGMA",
    "SENSOR_KIND_KEYS",
    # CSV files
    "EO_COLUMNS", "EO_SIGMA_COLUMNS", "OPK_COLUMNS", "NAV_COLUMNS", "CORRELATION", "IMAGES", "GROUND_POINTS", "IMAGE_POINTS", "STRIPS", "TRAJECTORY_CSV",
    "LINE_TIMES", "SATELLITE_IMAGES", "ROLES",
    # CSV files of the command line
    "ADJUSTED_IMAGES", "ADJUSTED_POINTS", "EXCHANGE_IDS", "georef_ground_points", "GEOREF_PIXELS", "RPC_GROUND_POINTS", "RPC_IMAGE_POINTS", "RPC_CONTROL",
    # sensor model files
    "TRAJECTORY_SAMPLES", "MODEL_TYPE_KEY", "FRAME_MODEL", "LINESCAN_MODEL", "RPC_MODEL", "EMPIRICAL_MODELS",
    "SATELLITE_MODEL",
]

FORMAT_VERSION = 1

# ---------------------------------------------------------------------------------------------
# ranges

COORDINATE_M = Range(-1e8, 1e8, "m")
LONGITUDE_DEG = Range(-180.0, 360.0, "deg")
LATITUDE_DEG = Range(-90.0, 90.0, "deg")
ANGLE_DEG = Range(-3600.0, 3600.0, "deg")
TIME_S = Range(-1e10, 1e10, "s")
PIXEL_PX = Range(-1e9, 1e9, "px")
FOCAL_PLANE_MM = Range(-1e5, 1e5, "mm")
#: Focal length and pixel size: positive focal-plane lengths.
LENGTH_MM = Range(maximum=1e5, unit="mm", positive=True)
LINE_PERIOD_S = Range(maximum=3600.0, unit="s", positive=True)
INTERVAL_S = Range(maximum=1e6, unit="s", positive=True)
#: Factors of the robust weight functions and the critical value of the w-test.
FACTOR = Range(maximum=1e6, positive=True)
TOLERANCE = Range(maximum=1.0, positive=True)
#: Self-calibration values (conventional units of the set) and line calibrations (file units).
CALIBRATION = Range(-1e6, 1e6)
#: Elements of a rotation matrix (checked orthonormal afterwards).
MATRIX_ELEMENT = Range(-2.0, 2.0)
#: Coefficients of normalised empirical equations; normalisation scales.
COEFFICIENT = Range(-1e15, 1e15)
SCALE = Range(1e-12, 1e9, positive=True)
SIGMA_MINIMUM, SIGMA_MAXIMUM = 1e-30, 1e6


def sigma_range(unit: str = "", *, fixed: bool = True) -> Range:
    """Sigmas in ``unit``: 0 (fixed, when ``fixed``) or SIGMA_MINIMUM .. SIGMA_MAXIMUM."""
    return Range(SIGMA_MINIMUM, SIGMA_MAXIMUM, unit, positive=True, zero=fixed)


IMAGE_SIZE = Integer(1, 10 ** 6, "px")
ROWS_MAXIMUM = 10 ** 9
DEGREE_MAXIMUM = 20
SELF_CALIBRATION_DEGREE_MAXIMUM = 10


def coordinate_cells(crs) -> tuple:
    """The cells of the ``x, y, z`` columns in the project CRS (a parsed ``pyproj.CRS`` or None).

    A geographic CRS (or a compound one with a geographic horizontal part) gives longitude,
    latitude and height; every other one metres.
    """
    horizontal = None if crs is None else (crs.sub_crs_list[0] if crs.is_compound else crs)
    if horizontal is not None and horizontal.is_geographic:
        return NumberCells(LONGITUDE_DEG), NumberCells(LATITUDE_DEG), NumberCells(COORDINATE_M)
    return (NumberCells(COORDINATE_M),) * 3


# ---------------------------------------------------------------------------------------------
# project.toml

DEFAULT_IMAGE_SIGMA_PX = 0.5
ROBUST_CHOICES = ("none", "huber", "seed")
OBJECT_SPACES = ("cartesian", "map_projection")
TRAJECTORY_MODELS = ("polynomial", "gnss_imu", "orientation_fixes")
SENSOR_TYPES = ("linescan", "rpc", "satellite")
#: The reader plugin of each [[sensors]] type.
SENSOR_KIND = {"linescan": "linescan", "rpc": "satellite", "satellite": "satellite"}
RPC_CORRECTIONS = ("shift", "shift_drift", "affine")
SATELLITE_CORRECTIONS = ("attitude", "attitude_rate", "attitude_position")
#: Interior parameters a frame camera's ``free`` may name (with a set: also its parameters).
FRAME_FREE = ("focal_length", "principal_point")
#: Names of a line sensor's ``free`` list: its focal length, every line parameter, or all.
SENSOR_FREE = ("focal_length", "calibration") + LINE_PARAMETERS
LINE_FREE = ("calibration",) + LINE_PARAMETERS

SIGMA_PX = Number(sigma_range("px", fixed=False))
SIGMA_MM = Number(sigma_range("mm"))
#: Values and sigmas of a camera's self-calibration set (conventional units of the set).
SELF_CALIBRATION_VALUE = Number(CALIBRATION)
SELF_CALIBRATION_SIGMA = Number(sigma_range(), noun="sigma")
_LINE_UNITS = ", ".join(f"{n} ({u})" for n, u in zip(LINE_PARAMETERS, LINE_UNITS))
_LINE_WHAT = "line calibration parameter {name}"

DEFAULTS = Table((
    Key("image_sigma", SIGMA_PX, DEFAULT_IMAGE_SIGMA_PX),
))

#: ``[adjustment]``: an absent key keeps the default of :class:`frame.block.AdjustmentSettings`.
ADJUSTMENT = Table((
    Key("max_iterations", Integer(1, 10 ** 6)),
    Key("robust", Choice(ROBUST_CHOICES)),
    Key("robust_a", Number(FACTOR)),
    Key("robust_b", Number(FACTOR)),
    Key("huber_k", Number(FACTOR)),
    Key("snooping", Boolean()),
    Key("snooping_critical", Number(FACTOR)),
    Key("snooping_max_removed", Integer(0, 10 ** 9)),
    Key("tolerance", Number(TOLERANCE)),
    Key("variance_components", Boolean()),
    Key("object_space", Choice(OBJECT_SPACES), "cartesian"),
))

NAVIGATION = Table((
    Key("boresight", Array(Number(ANGLE_DEG), 3, "an array of 3 angles (deg, about body x, y, z)"), [0.0, 0.0, 0.0]),
    Key("body_from_camera", Array(Array(Number(MATRIX_ELEMENT), 3), 3,
                                  "a 3 x 3 matrix (an array of 3 rows of 3 numbers)")),
))

#: ``[gnss_imu]``: how the GNSS/IMU observations of images.csv were recorded (:mod:`frame.gnss_imu`).
GNSS_IMU_FREE = ("lever_arm", "boresight")
STRIP_CORRECTIONS = ("none", "shift", "shift_drift")
LEVER_ARM_M = Range(-100.0, 100.0, "m")
GNSS_IMU = Table((
    Key("lever_arm", Array(Number(LEVER_ARM_M), 3, "an array of 3 lengths (m, image system x, y, z)"),
        [0.0, 0.0, 0.0]),
    Key("lever_arm_sigma", Array(Number(sigma_range("m")), 3, "an array of 3 sigmas (m; 0 fixed)"), [0.0, 0.0, 0.0]),
    Key("boresight", Array(Number(ANGLE_DEG), 3, "an array of 3 angles (deg, omega, phi, kappa)"), [0.0, 0.0, 0.0]),
    Key("boresight_sigma", Array(Number(sigma_range("deg")), 3, "an array of 3 sigmas (deg; 0 fixed)"),
        [0.0, 0.0, 0.0]),
    Key("free", Names(GNSS_IMU_FREE), []),
    Key("strip_correction", Choice(STRIP_CORRECTIONS), "none"),
    Key("strip_shift_sigma", Number(sigma_range("m", fixed=False))),
    Key("strip_drift_sigma", Number(sigma_range("m/s", fixed=False))),
))

#: ``[[cameras]]``: keys with spec None depend on the self-calibration set (read by the frame reader).
CAMERA = Table((
    Key("id", String("camera id"), REQUIRED, "a string"),
    Key("type", None, REQUIRED, '"frame"'),
    Key("focal_length", Number(LENGTH_MM), REQUIRED),
    Key("pixel_size", Number(LENGTH_MM), REQUIRED),
    Key("width", IMAGE_SIZE, REQUIRED, "a positive integer (px)"),
    Key("height", IMAGE_SIZE, REQUIRED, "a positive integer (px)"),
    Key("principal_point", Array(Number(FOCAL_PLANE_MM), 2), [0.0, 0.0]),
    Key("self_calibration", Choice(SET_NAMES), "none"),
    Key("free", None, []),
    Key("focal_length_sigma", SIGMA_MM),
    Key("principal_point_sigma", None),
    Key("self_calibration_degree", None),
    Key("self_calibration_values", None, {}),
    Key("self_calibration_sigma", None, {}),
    Key("earth_curvature", Boolean(), False),
    Key("refraction", Boolean(), False),
))

#: The keys every ``[[sensors]]`` table has; the rest depend on its type.
SENSOR_KIND_KEYS = Table((
    Key("id", String("sensor id"), REQUIRED, "a string"),
    Key("type", Choice(SENSOR_TYPES), REQUIRED),
))

LINE = Table((
    Key("id", String("line id"), REQUIRED, "a string"),
    Key("x", Number(FOCAL_PLANE_MM), REQUIRED),
    Key("y_offset", Number(FOCAL_PLANE_MM), 0.0),
    Key("free", Names(LINE_FREE), []),
    Key("calibration_values", ParameterTable(LINE_PARAMETERS, Number(CALIBRATION), _LINE_WHAT, _LINE_UNITS), {}),
    Key("calibration_sigma", ParameterTable(LINE_PARAMETERS, SELF_CALIBRATION_SIGMA, _LINE_WHAT, _LINE_UNITS), {}),
))

LINESCAN_SENSOR = Table(SENSOR_KIND_KEYS.keys + (
    Key("focal_length", Number(LENGTH_MM), REQUIRED),
    Key("pixel_size", Number(LENGTH_MM), REQUIRED),
    Key("detectors", IMAGE_SIZE, REQUIRED, "a positive integer"),
    Key("line_period", Number(LINE_PERIOD_S), REQUIRED),
    Key("principal_point", Array(Number(FOCAL_PLANE_MM), 2), [0.0, 0.0]),
    Key("lines", TableArray("sensors.lines"), REQUIRED),
    Key("calibration", Boolean(), False),
    Key("free", Names(SENSOR_FREE), []),
    Key("focal_length_sigma", SIGMA_MM),
    Key("calibration_sigma", LINE.key("calibration_sigma").spec, {}),
))

RPC_SENSOR = Table(SENSOR_KIND_KEYS.keys + (
    Key("correction", Choice(RPC_CORRECTIONS), "shift"),
))

SATELLITE_SENSOR = Table(SENSOR_KIND_KEYS.keys + (
    Key("correction", Choice(SATELLITE_CORRECTIONS), "attitude"),
    # absent: what the model file's product assumes (WorldView, DIMAP: all three; a CSM ISD: none)
    Key("aberration", Boolean(), None),
    Key("light_time", Boolean(), None),
    Key("refraction", Boolean(), None),
))

_DEGREE = Integer(-1, DEGREE_MAXIMUM)
#: ``[trajectory]``: an absent key keeps the default of :class:`pushbroom.linescan.block.TrajectorySettings`.
TRAJECTORY = Table((
    Key("model", Choice(TRAJECTORY_MODELS)),
    Key("degree", Integer(0, DEGREE_MAXIMUM)),
    Key("position_degree", _DEGREE),
    Key("attitude_degree", _DEGREE),
    Key("boresight", Boolean()),
    Key("fix_interval", Number(INTERVAL_S)),
    Key("interpolation_order", Integer(1, DEGREE_MAXIMUM)),
    Key("fix_position_sigma", Number(sigma_range("m", fixed=False))),
    Key("fix_attitude_sigma", Number(sigma_range("deg", fixed=False))),
    Key("smoothness_position_sigma", Number(sigma_range("m", fixed=False))),
    Key("smoothness_attitude_sigma", Number(sigma_range("deg", fixed=False))),
))

PROJECT = Table((
    Key("format", None, REQUIRED, f"format = {FORMAT_VERSION}"),
    Key("name", String()),
    Key("crs", String(), REQUIRED, '"local" or a CRS that pyproj accepts'),
    Key("defaults", DEFAULTS),
    Key("adjustment", ADJUSTMENT),
    Key("cameras", TableArray("cameras")),
    Key("navigation", NAVIGATION),
    Key("gnss_imu", GNSS_IMU),
    Key("sensors", TableArray("sensors")),
    Key("trajectory", TRAJECTORY),
))

# ---------------------------------------------------------------------------------------------
# CSV files

EO_COLUMNS = ("x", "y", "z", "omega", "phi", "kappa")
EO_SIGMA_COLUMNS = tuple(f"sigma_{c}" for c in EO_COLUMNS)
OPK_COLUMNS = ("omega", "phi", "kappa")
NAV_COLUMNS = ("roll", "pitch", "heading")
ROLES = ("control", "check")
_ANGLE = NumberCells(ANGLE_DEG)
_SIGMA_M = SigmaCells(sigma_range("m"))
_SIGMA_DEG = SigmaCells(sigma_range("deg"))


def _eo_columns(sample_sigmas: SigmaCells | None = None) -> tuple:
    """x, y, z, the attitude columns of both kinds and their sigma columns (all optional)."""
    position = _SIGMA_M if sample_sigmas is None else sample_sigmas
    angle = _SIGMA_DEG if sample_sigmas is None else SigmaCells(
        sigma_range("deg", fixed=False), sample_sigmas.phrase)
    return (tuple(Column(c, NumberCells(COORDINATE_M)) for c in "xyz")
            + tuple(Column(c, _ANGLE) for c in OPK_COLUMNS + NAV_COLUMNS)
            + tuple(Column(f"sigma_{c}", position, required=False) for c in "xyz")
            + tuple(Column(f"sigma_{c}", angle, required=False) for c in OPK_COLUMNS + NAV_COLUMNS))


_ATTITUDES = (OPK_COLUMNS + tuple(f"sigma_{c}" for c in OPK_COLUMNS),
              NAV_COLUMNS + tuple(f"sigma_{c}" for c in NAV_COLUMNS))

#: Correlation coefficients of weighted x, y, z (:mod:`.correlations`): optional, empty = 0.
CORRELATION = NumberCells(Range(-1.0, 1.0), allow_empty=True)
_CORRELATIONS = tuple(Column(c, CORRELATION, required=False) for c in ("corr_xy", "corr_xz", "corr_yz"))

#: The flight line and exposure time of an image, for the strips' GNSS corrections of ``[gnss_imu]``.
_STRIP_TIME = (Column("strip", IdCells(), required=False), Column("time", NumberCells(TIME_S), required=False))

IMAGES = CsvSchema("images.csv", (Column("image", IdCells()), Column("camera", IdCells())) + _eo_columns()
                   + _CORRELATIONS + _STRIP_TIME, _ATTITUDES)

GROUND_POINTS = CsvSchema("ground_points.csv", (
    Column("point", IdCells()),
    *(Column(c, NumberCells(COORDINATE_M)) for c in "xyz"),
    *(Column(f"sigma_{c}", _SIGMA_M) for c in "xyz"),
    Column("role", ChoiceCells(ROLES)),
    *_CORRELATIONS,
))

IMAGE_POINTS = CsvSchema("image_points.csv", (
    Column("point", IdCells()),
    Column("image", IdCells()),
    Column("col", NumberCells(PIXEL_PX)),
    Column("row", NumberCells(PIXEL_PX)),
    Column("sigma", SigmaCells(sigma_range("px", fixed=False)), required=False),
))

STRIPS = CsvSchema("strips.csv", (
    *(Column(c, IdCells()) for c in ("image", "strip", "sensor", "line")),
    Column("time0", NumberCells(TIME_S)),
    Column("rows", CountCells(1, ROWS_MAXIMUM, allow_empty=True, what="a positive integer number of rows"),
           required=False),
))

#: ``trajectory.csv``: sample sigmas are positive or empty (a GNSS/IMU sample cannot be fixed).
TRAJECTORY_CSV = CsvSchema("trajectory.csv", (Column("strip", IdCells()), Column("time", NumberCells(TIME_S)))
                           + _eo_columns(SigmaCells(sigma_range("m", fixed=False),
                                                    "a positive sigma {span} (a weighted observation) or an empty "
                                                    "cell: a GNSS/IMU sample cannot be fixed")), _ATTITUDES)

LINE_TIMES = CsvSchema("line_times.csv", (
    Column("image", IdCells()),
    Column("row", NumberCells(PIXEL_PX)),
    Column("time", NumberCells(TIME_S)),
))

SATELLITE_IMAGES = CsvSchema("satellite_images.csv", (
    Column("image", IdCells()),
    Column("sensor", IdCells()),
    Column("model", IdCells()),
))

#: The EO columns of the files ``pushbroom adjust`` writes (out/images.csv, out/trajectory.csv):
#: x, y, z, omega, phi, kappa and their optional sigmas (empty: undetermined).
_ADJUSTED_EO = (tuple(Column(c, NumberCells(COORDINATE_M)) for c in "xyz")
                + tuple(Column(c, _ANGLE) for c in OPK_COLUMNS)
                + tuple(Column(f"sigma_{c}", SigmaCells(sigma_range("m" if c in "xyz" else "deg")), required=False)
                        for c in EO_COLUMNS))

# ---------------------------------------------------------------------------------------------
# CSV files given on the command line (read with ``CsvSchema.read_file``; ``file`` is the
# placeholder of the usage line)

#: ``pushbroom ortho``: ``DIR/out/images.csv`` of ``pushbroom adjust``, the adjusted EO of frame
#: images in the project CRS (x, y, z read by :func:`coordinate_cells`); empty sigmas are
#: undetermined ones.
ADJUSTED_IMAGES = CsvSchema("out/images.csv", (
    Column("image", IdCells()),
    Column("camera", IdCells(), required=False),
) + _ADJUSTED_EO)


#: ``DIR/out/points.csv`` of ``pushbroom adjust``: the adjusted points in the project CRS (x, y, z
#: read by :func:`coordinate_cells`), their posterior sigmas (empty: undetermined) and role.
ADJUSTED_POINTS = CsvSchema("out/points.csv", (
    Column("point", IdCells()),
    *(Column(c, NumberCells(COORDINATE_M)) for c in "xyz"),
    *(Column(f"sigma_{c}", _SIGMA_M, required=False) for c in "xyz"),
    Column("role", ChoiceCells(ROLES + ("tie",))),
))

#: ``project_ids.csv`` beside a COLMAP model that ``pushbroom convert`` exported: the project id of
#: every CAMERA_ID and POINT3D_ID, each point with one of its observations (image, col, row; empty
#: for cameras) by which the model is checked to still number its points so
#: (docs/exchange-formats.md).
EXCHANGE_IDS = CsvSchema("project_ids.csv", (
    Column("kind", ChoiceCells(("camera", "point"))),
    Column("colmap_id", CountCells(0, 10 ** 15 - 1, what="an integer COLMAP id")),
    Column("project_id", IdCells()),
    Column("image", IdCells(allow_empty=True)),
    Column("col", NumberCells(PIXEL_PX, allow_empty=True)),
    Column("row", NumberCells(PIXEL_PX, allow_empty=True)),
))

#: The ``point`` column of the point files of the command line: optional (without it the points are
#: named by their row numbers from 0).
_POINT_ID = Column("point", IdCells(), required=False)


def georef_ground_points(geographic: bool) -> CsvSchema:
    """``pushbroom georef --to-image GROUND.csv``: ``x,y,z`` in ``--crs``, longitude, latitude
    (deg) and height (m) when ``geographic``, else metres (projected or body-fixed Cartesian);
    optional ``point``, further columns kept (docs/satellite.md)."""
    cells = ((NumberCells(LONGITUDE_DEG), NumberCells(LATITUDE_DEG), NumberCells(COORDINATE_M)) if geographic
             else (NumberCells(COORDINATE_M),) * 3)
    return CsvSchema("GROUND.csv", (_POINT_ID,) + tuple(Column(c, cell) for c, cell in zip("xyz", cells)),
                     extra_columns=True)


#: ``pushbroom georef --to-ground PIXELS.csv``: pixels (0, 0 the centre of the top-left pixel) and
#: heights above the body's ellipsoid (m); optional ``point``, further columns kept.
GEOREF_PIXELS = CsvSchema("PIXELS.csv", (
    _POINT_ID,
    Column("col", NumberCells(PIXEL_PX)),
    Column("row", NumberCells(PIXEL_PX)),
    Column("h_ellipsoidal", NumberCells(COORDINATE_M)),
), extra_columns=True)

_RPC_GROUND = (Column("lon", NumberCells(LONGITUDE_DEG)), Column("lat", NumberCells(LATITUDE_DEG)),
               Column("h", NumberCells(COORDINATE_M)))
_RPC_PIXEL = (Column("col", NumberCells(PIXEL_PX)), Column("row", NumberCells(PIXEL_PX)))
#: ``pushbroom rpc project RPC POINTS.csv``: ``lon,lat,h`` (deg, deg, m), optional ``point``,
#: further columns kept (docs/rpc.md).
RPC_GROUND_POINTS = CsvSchema("POINTS.csv", (_POINT_ID,) + _RPC_GROUND, extra_columns=True)
#: ``pushbroom rpc localize RPC POINTS.csv``: ``col,row,h`` (px, px, m), optional ``point``,
#: further columns kept.
RPC_IMAGE_POINTS = CsvSchema("POINTS.csv", (_POINT_ID,) + _RPC_PIXEL + (Column("h", NumberCells(COORDINATE_M)),),
                             extra_columns=True)
#: ``pushbroom rpc refine RPC CONTROL.csv OUT`` (and ``--check CHECK.csv``): ``lon,lat,h,col,row``,
#: optional ``point`` and ``sigma`` (px; an empty cell or no column: ``--sigma-px``), further
#: columns ignored.
RPC_CONTROL = CsvSchema("CONTROL.csv", (_POINT_ID,) + _RPC_GROUND + _RPC_PIXEL + (
    Column("sigma", SigmaCells(sigma_range("px", fixed=False), "a positive sigma {span} or an empty cell (the "
                               "default --sigma-px)"), required=False),), extra_columns=True)

# ---------------------------------------------------------------------------------------------
# sensor model files (docs/ortho.md): one table per ``type``

#: The trajectory samples of a ``type = "linescan"`` model file (and ``out/trajectory.csv``):
#: ``time`` and the EO in omega, phi, kappa, optional ``strip`` and sigma columns (not used).
TRAJECTORY_SAMPLES = CsvSchema("trajectory.csv", (
    Column("strip", IdCells(), required=False),
    Column("time", NumberCells(TIME_S)),
) + _ADJUSTED_EO)

MODEL_TYPE_KEY = "type"
_FILE = String("file name")
_CRS = Key("crs", String(), "local")

FRAME_MODEL = Table((
    Key("type"),
    _CRS,
    Key("camera", Table((
        Key("focal_length", Number(LENGTH_MM), REQUIRED),
        Key("pixel_size", Number(LENGTH_MM), REQUIRED),
        Key("width", IMAGE_SIZE, REQUIRED),
        Key("height", IMAGE_SIZE, REQUIRED),
        Key("principal_point", Array(Number(FOCAL_PLANE_MM), 2), [0.0, 0.0]),
    )), REQUIRED),
    Key("exterior", Table(tuple(Key(c, Number(COORDINATE_M), REQUIRED) for c in "xyz")
                          + tuple(Key(c, Number(ANGLE_DEG), REQUIRED) for c in OPK_COLUMNS)), REQUIRED),
))

LINESCAN_MODEL = Table((
    Key("type"),
    _CRS,
    Key("sensor", Table((
        Key("id", String(), "sensor"),
        Key("focal_length", Number(LENGTH_MM), REQUIRED),
        Key("pixel_size", Number(LENGTH_MM), REQUIRED),
        Key("detectors", IMAGE_SIZE, REQUIRED),
        Key("line_period", Number(LINE_PERIOD_S), REQUIRED),
        Key("principal_point", Array(Number(FOCAL_PLANE_MM), 2), [0.0, 0.0]),
    )), REQUIRED),
    Key("line", Table((
        Key("id", String(), "line"),
        Key("x", Number(FOCAL_PLANE_MM), REQUIRED),
        Key("y_offset", Number(FOCAL_PLANE_MM), 0.0),
    )), REQUIRED),
    Key("trajectory", _FILE, REQUIRED),
    Key("strip", String()),
    Key("interpolation_order", Integer(1, DEGREE_MAXIMUM), 3),
    Key("time0", Number(TIME_S), REQUIRED),
    Key("rows", Integer(1, ROWS_MAXIMUM), REQUIRED),
    Key("boresight", Array(Number(ANGLE_DEG), 3)),
))

RPC_MODEL = Table((
    Key("type"),
    Key("file", _FILE, REQUIRED),
    Key("width", Integer(1, ROWS_MAXIMUM, "px")),
    Key("height", Integer(1, ROWS_MAXIMUM, "px")),
))

def _normalisation(dimensions: int, offset: Range) -> Table:
    return Table((Key("offset", Array(Number(offset), dimensions), REQUIRED),
                  Key("scale", Array(Number(SCALE), dimensions), REQUIRED)))


def _empirical_model(coefficients: int) -> Table:
    return Table((
        Key("type"),
        _CRS,
        Key("width", Integer(1, ROWS_MAXIMUM, "px"), REQUIRED),
        Key("height", Integer(1, ROWS_MAXIMUM, "px"), REQUIRED),
        Key("coefficients", Array(Number(COEFFICIENT), coefficients), REQUIRED),
        Key("ground_normalisation", _normalisation(3, COORDINATE_M), REQUIRED),
        Key("image_normalisation", _normalisation(2, PIXEL_PX), REQUIRED),
    ))


#: ``type = "dlt"`` (11 coefficients of the normalised equations) and ``"affine"`` (8).
EMPIRICAL_MODELS = {"dlt": _empirical_model(11), "affine": _empirical_model(8)}

SATELLITE_MODEL = Table((
    Key("type"),
    Key("metadata", _FILE, REQUIRED),
    Key("aberration", Boolean(), True),
    Key("refraction", Boolean(), True),
))
