"""Satellite images of a project folder, as data (docs/project-format.md, "Satellite and RPC blocks").

What the project reader (:mod:`pushbroom.project.satellite_reader`) hands over: the ``[[sensors]]``
of type ``"rpc"`` and ``"satellite"``, the images of ``satellite_images.csv`` with the model of each
already loaded (an :class:`pushbroom.rpc.RPC`, or the metadata that
:func:`pushbroom.satellite.read_satellite_metadata` reads), and the image points of these images.
Pure data: the adjustment of such blocks builds on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frame.block import ImageObservationTable

__all__ = ["SatelliteSensorSpec", "SatelliteImageTable", "SatelliteImages"]


@dataclass(frozen=True)
class SatelliteSensorSpec:
    """One ``[[sensors]]`` table of type ``"rpc"`` or ``"satellite"``.

    ``correction`` is what the adjustment estimates per image: for ``rpc`` ``"shift"``,
    ``"shift_drift"`` or ``"affine"`` (in image space); for ``satellite`` ``"attitude"`` (3 bias
    angles), ``"attitude_rate"`` (bias and rate) or ``"attitude_position"`` (bias, rate and a
    position offset).  ``aberration``, ``light_time`` and ``refraction`` (satellite only) switch
    the velocity aberration, light time and atmospheric refraction corrections of the rigorous
    model; None keeps what the model file's product assumes (WorldView and DIMAP: all three, a
    CSM ISD: none, its ephemeris being corrected already).
    """

    id: str
    type: str                         # "rpc" or "satellite"
    correction: str
    aberration: bool | None = None    # satellite only
    light_time: bool | None = None    # satellite only
    refraction: bool | None = None    # satellite only


@dataclass
class SatelliteImageTable:
    """The rows of ``satellite_images.csv``.

    ids, sensor_ids : ndarray of str, shape (n,)
    model_paths : list of Path
        The resolved model file of each image.
    models : list
        The loaded model of each image: an ``RPC`` for ``rpc`` sensors, the metadata of
        ``read_satellite_metadata`` (with ``n_rows``, ``n_cols`` and ``sensor(corrections)``) for
        ``satellite`` sensors.
    """

    ids: np.ndarray
    sensor_ids: np.ndarray
    model_paths: list
    models: list

    def __len__(self):
        return len(self.ids)


@dataclass
class SatelliteImages:
    """The satellite part of a block: sensors by id, images, and the image points of these images."""

    sensors: dict
    images: SatelliteImageTable
    observations: ImageObservationTable  # the image points of the satellite images
