"""Adapters of the library's sensor models to the sensor interface of :mod:`pushbroom.georef.sensor`.

One module per model family: :mod:`.linescan` (rigorous line scanners of a pushbroom block),
:mod:`.rpc` (RPC00B), :mod:`.empirical` (DLT, affine with elevation), :mod:`.satellite` (the
rigorous satellite line sensor, and of any body), :mod:`.computation_frame` for sensors oriented in a
project's ENU computation frame, and :mod:`.geodetic` for a Cartesian sensor seen in geodetic
coordinates (what an RPC of it is written in).  Each adapter only translates shapes, units and statuses; the
geometry is the wrapped model's own.
"""

from .computation_frame import InFrameSensor
from .empirical import EmpiricalSensor
from .geodetic import GeodeticSensor
from .linescan import LineScanSensor
from .rpc import RPCSensor
from .satellite import BodyGeodeticSensor, SatelliteSensor

__all__ = ["InFrameSensor", "EmpiricalSensor", "GeodeticSensor", "LineScanSensor", "RPCSensor", "BodyGeodeticSensor",
           "SatelliteSensor"]
