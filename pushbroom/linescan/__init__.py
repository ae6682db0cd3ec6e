"""Rigorous pushbroom models: line sensors whose exterior orientation follows a trajectory in time.

- :mod:`.sensor`: line timing and the focal plane of CCD lines;
- :mod:`.calibration`: self-calibration of the CCD lines (offsets, scale, rotation, bending) and
  the focal length;
- :mod:`.interpolation`: GNSS/IMU samples interpolated at any time (Lagrange, rotation vectors);
- trajectory models, each a set of parameter blocks of the core: :mod:`.polynomial`,
  :mod:`.gnss_imu`, :mod:`.orientation_fixes`;
- :mod:`.residuals`: the per-scan-line collinearity residual kind;
- :mod:`.image_model`: a line image as a :class:`pushbroom.linesensor.LineSensorModel`, whose
  ``project`` (ground to image) and ``localize`` (image + height to ground) are those of every line
  sensor.
"""

from .calibration import LineCalibration
from .gnss_imu import GnssImuTrajectory
from .interpolation import SampledTrajectory
from .orientation_fixes import OrientationFixesTrajectory
from .polynomial import PolynomialTrajectory
from .image_model import line_image_model
from .sensor import CcdLine, LineSensor, LineTimeTable, ads_sensor
from .trajectory import Strip

__all__ = ["CcdLine", "LineCalibration", "LineSensor", "LineTimeTable", "ads_sensor", "SampledTrajectory", "Strip", "PolynomialTrajectory",
           "GnssImuTrajectory", "OrientationFixesTrajectory", "line_image_model"]
