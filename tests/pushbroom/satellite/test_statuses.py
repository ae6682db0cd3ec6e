"""Every status of the one vocabulary on every kind of line sensor, and never a wrong 'ok'.

The same cases on an aerial CCD line, a synthetic satellite, DIMAP, WorldView-1 and the two CSM
ISDs (the last three from ../shared/data): a point inside, behind the sensor, off the detector,
far ahead of the image, not a number; pixels off the detector and off the rows; a height above
the sensor; and the round trip of the inside point.
"""

from __future__ import annotations

import numpy as np
import pytest

from helpers.shared_data import shared_data
from pushbroom.linesensor import BEHIND, OK, OUTSIDE_DETECTOR, OUTSIDE_TIME, EllipsoidHeight, Plane

from .conftest import synthetic_sensor
from .test_dimap import write_dimap


def _aerial():
    from pushbroom.linescan import ads_sensor, line_image_model
    from pushbroom.simulate.ads_block import AdsBlockSpec, simulate_ads_block

    sim = simulate_ads_block(AdsBlockSpec(strips=1, length_m=600.0, tie_spacing_m=300.0, check_points=2, seed=3))
    strip = sim.block.strips[0]
    time0 = next(value[1] for key, value in strip.images.items() if key.endswith("_N02"))
    return line_image_model(ads_sensor(), "N02", time0, sim.true_trajectories[0], rows=4000), 300.0


def _dimap(tmp_path):
    from pushbroom.satellite.dimap import read_dimap

    return read_dimap(write_dimap(tmp_path / "DIM_TEST.XML")).sensor(), 100.0


def _worldview(tmp_path):
    from pushbroom.satellite.worldview import read_worldview

    return read_worldview(shared_data("worldview", "WV01_2012_full_metadata.xml")).sensor(), 50.0


def _isd(name):
    def build(tmp_path):
        from pushbroom.satellite import read_csm_isd

        return read_csm_isd(shared_data("usgscsm", name)).sensor(), 0.0
    return build


SENSORS = {
    "aerial": lambda tmp_path: _aerial(),
    "synthetic satellite": lambda tmp_path: (synthetic_sensor(), 100.0),
    "DIMAP": _dimap,
    "WorldView-1": _worldview,
    "CSM orbital": _isd("orbitalLineScan.json"),
    "CSM CTX": _isd("ctxLineScan.json"),
}


def _surface(model, height):
    return Plane(height) if model.body.ellipsoid is None else EllipsoidHeight(model.body.ellipsoid, height)


@pytest.mark.parametrize("kind", list(SENSORS))
def test_every_status_on_every_sensor(kind, tmp_path):
    model, height = SENSORS[kind](tmp_path)
    n_cols, n_rows = model.n_cols, model.n_rows
    mid_col, mid_row = (n_cols - 1) / 2.0, (n_rows - 1) / 2.0
    inside = model.localize([mid_col], [mid_row], height)
    assert inside.status.tolist() == [OK]
    centre, camera_from_world = model.trajectory.pose(model.datation.time(np.array([mid_row])))
    # off the detector: the straight ray of a column a fifth of the width before the first one
    off_col = -0.2 * n_cols - 3.0
    d = model.line_of_sight.directions(np.array([off_col]))
    ray = camera_from_world[0].T @ (d[0] / np.linalg.norm(d[0]))
    off, status = _surface(model, height).intersect(centre, ray[None, :])
    assert status.tolist() == [OK]
    # far ahead: ten times the trajectory's own travel beyond the inside point
    first, _ = model.trajectory.pose(np.array([model.trajectory.time_span[0]]))
    last, _ = model.trajectory.pose(np.array([model.trajectory.time_span[1]]))
    far = inside.xyz[0] + 10.0 * (last[0] - first[0])
    points = np.vstack([inside.xyz[0], 2 * centre[0] - inside.xyz[0], off[0], far, [np.nan, 0.0, 0.0]])
    res = model.project(points)
    assert res.status.tolist() == [OK, BEHIND, OUTSIDE_DETECTOR, OUTSIDE_TIME, OUTSIDE_TIME]
    assert np.isnan(res.col[1:]).all() and np.isnan(res.row[1:]).all()
    assert abs(res.col[0] - mid_col) < 1e-4 and abs(res.row[0] - mid_row) < 1e-4
    # localize: columns and rows off the image
    loc = model.localize([-30.5, n_cols + 29.5, mid_col, mid_col], [mid_row, mid_row, -5.0, n_rows + 4.5], height)
    assert loc.status.tolist() == [OUTSIDE_DETECTOR, OUTSIDE_DETECTOR, OUTSIDE_TIME, OUTSIDE_TIME]
    assert np.isnan(loc.xyz).all()
    # a height above the sensor is reached only behind it (never through the body)
    above = model.localize([mid_col], [mid_row], 3.0 * np.linalg.norm(centre[0] - inside.xyz[0]) + height)
    assert above.status.tolist() == [BEHIND] and np.isnan(above.xyz).all()
