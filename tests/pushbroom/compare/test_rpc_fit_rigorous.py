"""RPCs fitted terrain-independently to rigorous sensor models, checked on independent points.

- the real WorldView-1 rigorous model (ephemeris, attitude, detector geometry, aberration and
  refraction) of ``../shared/data/worldview``: a satellite strip, RMS within 0.05 px;
- the line-scanner model of pushbroom.linescan on a smooth trajectory (within 0.05 px), and on
  an aircraft's turbulent GNSS/IMU trajectory, which a cubic rational function cannot follow.
"""

import numpy as np
import pytest

from helpers.shared_data import shared_data
from pushbroom.compare.apriori import apriori_images, fit_image_rpc
from pushbroom.rpc.fit import height_range
from pushbroom.compare.geodetic import GeodeticMapping
from pushbroom.linescan.trajectory import Strip
from pushbroom.rpc.fit import fit_rpc
from pushbroom.simulate.ads_block import AdsBlockSpec, simulate_ads_block



def _independent_errors(project, rpc, bounds, n=3000, seed=5):
    """|RPC - rigorous| (px) at random ground points of the box (none on either grid)."""
    rng = np.random.default_rng(seed)
    lon = rng.uniform(bounds[0], bounds[1], n)
    lat = rng.uniform(bounds[2], bounds[3], n)
    h = rng.uniform(bounds[4], bounds[5], n)
    col, row = project(lon, lat, h)
    ok = np.isfinite(col) & np.isfinite(row)
    c, r = rpc.project(lon[ok], lat[ok], h[ok])
    return np.hypot(c - col[ok], r - row[ok])


def test_rpc_fitted_to_the_worldview_rigorous_model():
    """RMS within 0.05 px on the independent grid; the maximum 0.09 px, not 0.05: the attitude
    and ephemeris tables carry motion a cubic cannot follow (the same with aberration and
    refraction switched off; the vendor's own RPC scatters by 0.041 px about this model)."""
    from pushbroom.satellite.worldview import read_worldview

    from pushbroom.georef.adapters import SatelliteSensor

    metadata = read_worldview(shared_data("worldview", "WV01_2012_full_metadata.xml"))
    sensor = SatelliteSensor(metadata.sensor())  # geodetic ground coordinates
    # Ground box of the image: its border localized at the lowest and highest heights.
    c = np.linspace(0, sensor.width - 1, 9)
    r = np.linspace(0, sensor.height - 1, 9)
    col = np.concatenate([c, c, np.zeros(9), np.full(9, sensor.width - 1.0)])
    row = np.concatenate([np.zeros(9), np.full(9, sensor.height - 1.0), r, r])
    heights = (-200.0, 600.0)
    lons, lats = [], []
    for h in heights:
        lon, lat, ok = sensor.localize(col, row, np.full(col.shape, h))
        assert np.all(ok)
        lons.append(lon)
        lats.append(lat)
    lon, lat = np.concatenate(lons), np.concatenate(lats)
    bounds = (lon.min(), lon.max(), lat.min(), lat.max(), *heights)

    def project(lon, lat, h):
        c, r, ok = sensor.project(lon, lat, h)
        return np.where(ok, c, np.nan), np.where(ok, r, np.nan)

    rpc, report = fit_rpc(project, bounds, width=sensor.width, height=sensor.height)
    print(f"\nWorldView-1 ({sensor.width} x {sensor.height} px): {report}")
    assert report.n_check > 0.9 * 30 * 30 * 13
    assert report.rms_error_px < 0.05
    assert report.max_error_px < 0.1
    errors = _independent_errors(project, rpc, bounds, n=2000)
    print(f"random points: max {errors.max():.3g} px, RMS {np.sqrt(np.mean(errors**2)):.3g} px")
    assert len(errors) > 1500
    assert np.sqrt(np.mean(errors**2)) < 0.05
    assert errors.max() < 0.1


@pytest.fixture(scope="module")
def ads():
    return simulate_ads_block(AdsBlockSpec(strips=1, length_m=800.0, tie_spacing_m=200.0, check_points=4,
                                           gnss_rate_hz=50.0, seed=2024)).block


def _smooth(block):
    """The block with its strip flown on a smooth path (slow drifts, no turbulence)."""
    s = block.strips[0]
    t = s.times_s
    u = (t - t.mean()) / np.ptp(t)
    x = np.interp(t, [t[0], t[-1]], [s.positions_m[0, 0], s.positions_m[-1, 0]])
    positions = np.stack([x, 3.0 + 2.0 * u, 2300.0 + 1.5 * u**2], axis=1)
    opk = np.stack([np.radians(0.5 + 0.2 * u), np.radians(-0.3 + 0.1 * u**2), np.radians(1.0 + 0.1 * u)], axis=1)
    block.strips[0] = Strip(s.id, s.sensor, t, positions, opk, s.sigma, s.images)
    return block


def _fit_all(block):
    mapping = GeodeticMapping.for_block(block)
    heights = height_range(block.ground_points.xyz[:, 2])
    out = []
    for image in apriori_images(block):
        fit = fit_image_rpc(image, mapping, heights)

        def project(lon, lat, h, image=image):
            cr = image.project(mapping.from_geodetic(lon, lat, h))
            return cr[:, 0], cr[:, 1]

        rpc = fit.rpc
        b = (rpc.lon_off - rpc.lon_scale, rpc.lon_off + rpc.lon_scale, rpc.lat_off - rpc.lat_scale,
             rpc.lat_off + rpc.lat_scale, rpc.height_off - rpc.height_scale, rpc.height_off + rpc.height_scale)
        out.append((image.image_id, fit.report, _independent_errors(project, rpc, b)))
    return out


def test_rpc_fitted_to_a_smooth_line_scanner_strip_within_0_05_px():
    block = simulate_ads_block(AdsBlockSpec(strips=1, length_m=800.0, tie_spacing_m=200.0, check_points=4,
                                            gnss_rate_hz=50.0, seed=2024)).block
    for image_id, report, errors in _fit_all(_smooth(block)):
        print(f"\n{image_id} (smooth): {report}; random points max {errors.max():.3g} px")
        assert report.n_check > 5000 and len(errors) > 1000
        assert report.max_error_px < 0.05
        assert errors.max() < 0.05


def test_rpc_cannot_follow_an_aircraft_line_image(ads):
    """Turbulence (0.4 deg attitude waves of 6-15 s within a 20 s strip) is not a cubic: tens of px."""
    for image_id, report, errors in _fit_all(ads):
        print(f"\n{image_id} (GNSS/IMU of the aircraft): {report}")
        rms = np.sqrt(np.mean(errors**2))
        assert report.rms_error_px > 10.0
        assert rms > 10.0


def _simulated_satellite(roll_deg=15.0):
    """A simulated strip: polar orbit at 630 km (ECEF, with the Earth's rotation), yaw-steered nadir
    attitude rolled across track, 6000 x 8000 px at 0.8 m (pushbroom.simulate.orbit)."""
    from pushbroom.georef.adapters import SatelliteSensor
    from pushbroom.simulate.orbit import OrbitSpec, simulated_satellite

    return SatelliteSensor(simulated_satellite(OrbitSpec(roll_deg=roll_deg, inclination_deg=90.0)))


def test_rpc_fitted_to_a_simulated_satellite_strip_within_0_05_px():
    sensor = _simulated_satellite()
    c = np.linspace(0, sensor.width - 1, 9)
    r = np.linspace(0, sensor.height - 1, 9)
    col = np.concatenate([c, c, np.zeros(9), np.full(9, sensor.width - 1.0)])
    row = np.concatenate([np.zeros(9), np.full(9, sensor.height - 1.0), r, r])
    heights = (-100.0, 2500.0)
    ground = [sensor.localize(col, row, np.full(col.shape, h)) for h in heights]
    assert all(np.all(g[2]) for g in ground)
    lon = np.concatenate([g[0] for g in ground])
    lat = np.concatenate([g[1] for g in ground])
    bounds = (lon.min(), lon.max(), lat.min(), lat.max(), *heights)

    def project(lon, lat, h):
        c, r, ok = sensor.project(lon, lat, h)
        return np.where(ok, c, np.nan), np.where(ok, r, np.nan)

    rpc, report = fit_rpc(project, bounds, width=sensor.width, height=sensor.height)
    errors = _independent_errors(project, rpc, bounds, n=2000)
    print(f"\nsimulated satellite strip (15 deg roll): {report}; random points max {errors.max():.3g} px")
    assert report.n_check > 0.8 * 30 * 30 * 13 and len(errors) > 1500
    assert report.max_error_px < 0.05
    assert errors.max() < 0.05
